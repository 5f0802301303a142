"""
Screw-kinematics core of screw_calib: numpy and scipy only.

Conventions (stated once, used everywhere in the package)
---------------------------------------------------------
- Units: SI throughout (metres, seconds, radians, m/s^2, rad/s). Prismatic joint positions in m.
- Twist / unit screw ``S = [w; v]`` (shape (6,)), angular part first, with ``v = -w x q`` for a
  revolute joint whose axis ``w`` passes through point ``q`` (Modern Robotics, pytransform3d).
  A prismatic joint has ``w = 0`` and ``v`` = its unit direction.
- Reference frame: the IMU frame at the home pose (``reference_frame``, default ``imu_home``).
  Every screw is written in it, and ``T(home) = I``.
- Forward kinematics: ``T(q) = exp([S_1](q_1 - h_1)) ... exp([S_n](q_n - h_n))``, base joint
  first; ``T(q)`` is the pose of the IMU (tip) frame in the reference frame.
- Joint ``point``: the foot of the perpendicular from the reference origin to the joint axis.
- Accelerometer output is specific force (REP-145): ``f = R^T (a - g)``, reading ``+9.81`` upward
  at rest in gravity.
- Quaternions in the core are ``[x, y, z, w]`` (as ROS messages), normalised, ``w >= 0`` when
  produced.
- Time stamps are integer nanoseconds (``stamp_ns``, int64); durations in float seconds.
- Arrays: poses ``(..., 4, 4)``, Jacobians ``(6, n)`` (batched ``(N, 6, n)``).
"""

"""
screw_calib: identify a serial arm's screw axes from one IMU at its tip.

Layers: ``screw_calib.core`` (numpy/scipy only), ``screw_calib.io`` (messages, bags, files),
``screw_calib.nodes`` (thin rclpy wrappers).
"""

__version__ = '0.1.0'

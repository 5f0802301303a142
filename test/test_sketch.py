"""
The link sketch (and the URDF visuals drawn from it) stays on the arm for real and random chains.

The reach bound is independent of the sketch: every point of a modified-DH chain lies within
``sum(|a| + |d|)`` of the base origin, plus the IMU mount offset. Identified parallel joints are
never exactly parallel, so each chain is also checked after a perturbation of the size an
identification leaves (hundredths of a degree, tenths of a millimetre).
"""

import dataclasses
import math

import numpy as np
import pytest

from screw_calib.core.description import link_sketch, urdf_from_model
from screw_calib.core.kinematics import (
    arm_from_modified_dh, ArmModel, imu_mount_transform, ModifiedDHRow, PANDA_DH, PANDA_HOME,
    RANGER_MARK1_DH, RANGER_MARK1_HOME, rotation_about_axis, UR5E_DH, UR5E_HOME)
from test_urdf import visual_endpoints
import yourdfpy

DEG = math.pi / 180.0


def random_chain_rows(rng: np.random.Generator, dof: int) -> tuple[ModifiedDHRow, ...]:
    """Random modified-DH rows: many parallel (alpha 0, pi) and intersecting (a 0) pairs."""
    rows = []
    for _ in range(dof):
        alpha = rng.choice([0.0, math.pi, 0.5 * math.pi, -0.5 * math.pi,
                            rng.uniform(-math.pi, math.pi)])
        a = 0.0 if rng.random() < 0.4 else rng.uniform(-0.6, 0.6)
        d = 0.0 if rng.random() < 0.4 else rng.uniform(-0.4, 0.4)
        rows.append(ModifiedDHRow(float(alpha), float(a), float(d),
                                  theta=float(rng.uniform(-math.pi, math.pi))))
    rows.append(ModifiedDHRow(0.0, 0.0, float(rng.uniform(0.05, 0.3)), type='fixed'))
    return tuple(rows)


def reach_m(rows: tuple[ModifiedDHRow, ...]) -> float:
    """Upper bound on the distance of any point of the chain from the base origin [m]."""
    mount = imu_mount_transform()
    return sum(abs(row.a) + abs(row.d) for row in rows) + float(np.linalg.norm(mount[:3, 3]))


def perturbed(model: ArmModel, rng: np.random.Generator, angle_deg: float = 0.02,
              shift_mm: float = 0.2) -> ArmModel:
    """Model with every axis tilted and every point moved by identification-sized errors."""
    joints = []
    for joint in model.joints:
        turn = rotation_about_axis(_unit(rng.normal(size=3)), angle_deg * DEG)
        joints.append(dataclasses.replace(joint, axis=turn @ joint.axis,
                                          point=joint.point + rng.normal(size=3) * 1e-3
                                          * shift_mm))
    return ArmModel(tuple(joints), reference_frame=model.reference_frame,
                    imu_frame=model.imu_frame)


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / np.linalg.norm(vector)


def chains() -> list[tuple[str, tuple[ModifiedDHRow, ...], tuple[float, ...]]]:
    """Named (rows, home) pairs: the three real arms and eight random ones."""
    rng = np.random.default_rng(13)
    named = [('ranger', RANGER_MARK1_DH, RANGER_MARK1_HOME), ('ur5e', UR5E_DH, UR5E_HOME),
             ('panda', PANDA_DH, PANDA_HOME)]
    for k in range(8):
        dof = int(rng.integers(3, 8))
        named.append((f'random_{k}', random_chain_rows(rng, dof),
                      tuple(rng.uniform(-1.0, 1.0, dof))))
    return named


CHAINS = chains()


@pytest.mark.parametrize('name, rows, home', CHAINS, ids=[c[0] for c in CHAINS])
@pytest.mark.parametrize('identified', [False, True], ids=['exact', 'identified'])
def test_every_urdf_visual_stays_within_the_arms_reach(tmp_path, name, rows, home, identified):
    model, base_to_reference = arm_from_modified_dh(rows, home, imu_mount=imu_mount_transform())
    rng = np.random.default_rng(sum(map(ord, name)))
    if identified:
        model = perturbed(model, rng)
    base_origin = np.linalg.inv(base_to_reference)[:3, 3]   # base origin, reference frame
    reach = reach_m(rows)
    path = tmp_path / 'arm.urdf'
    path.write_text(urdf_from_model(model), encoding='utf-8')
    robot = yourdfpy.URDF.load(str(path), load_meshes=False)
    poses = np.vstack([model.home, model.home + rng.uniform(-1.5, 1.5, (5, model.dof))])
    for q in poses:
        robot.update_cfg(dict(zip(model.names, q)))
        ends = visual_endpoints(robot, model.reference_frame)
        distance = np.linalg.norm(ends - base_origin, axis=1)
        assert distance.max() <= 1.02 * reach, (
            f'{name}: a visual ends {distance.max():.3f} m from the base, reach {reach:.3f} m')
        sketch = link_sketch(model, q)
        assert np.linalg.norm(sketch.points - base_origin, axis=1).max() <= 1.02 * reach


def test_near_parallel_joints_are_sketched_like_parallel_ones():
    # Ranger joints 2 and 3 are parallel; tilted by 0.001 deg the common normal's feet lie
    # kilometres away, and the sketch must look the same as for the exact arm.
    model, _ = arm_from_modified_dh(RANGER_MARK1_DH, RANGER_MARK1_HOME)
    joints = list(model.joints)
    turn = rotation_about_axis(_unit(np.cross(joints[1].axis, [0.3, 0.5, 0.8])), 1e-3 * DEG)
    joints[2] = dataclasses.replace(joints[2], axis=turn @ joints[2].axis)
    tilted = ArmModel(tuple(joints), reference_frame=model.reference_frame,
                      imu_frame=model.imu_frame)
    exact, near = polyline_samples(link_sketch(model).points), polyline_samples(
        link_sketch(tilted).points)
    gaps = np.linalg.norm(exact[:, None, :] - near[None, :, :], axis=2)
    assert max(gaps.min(axis=0).max(), gaps.min(axis=1).max()) < 1e-3   # Hausdorff [m]


def polyline_samples(points: np.ndarray, per_segment: int = 50) -> np.ndarray:
    """Points spread along a polyline (every segment cut into ``per_segment`` pieces)."""
    fractions = np.linspace(0.0, 1.0, per_segment)[:, None]
    return np.vstack([start + fractions * (end - start)
                      for start, end in zip(points[:-1], points[1:])])

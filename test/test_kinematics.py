"""Forward kinematics, Jacobians and the link sketch against references and independent checks."""

import math

import modern_robotics as mr
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from screw_calib.core.description import common_normal_feet, link_sketch, project_point_onto_line
from screw_calib.core.errors import ModelError, ShapeError
from screw_calib.core.kinematics import (
    adjoint, ArmModel, body_jacobian, chain_for, cross, dh_frames, exp_twist, invert_transform,
    Joint, KinematicChain, matrix_from_quaternion, matrix_from_rotation_vector,
    quaternion_from_matrix, ranger_mark1, RANGER_MARK1_DH, RANGER_MARK1_HOME,
    rotation_vector_from_matrix, seven_dof_arm, skew, space_jacobian, thesis_table_5_1_arm,
    tip_pose_from_joints)
from screw_calib.core.kinematics import chain as kinematics

# Modern Robotics (Lynch & Park), Example 4.5 / 4.7 depending on the edition: the UR5 6R arm.
UR5_W1, UR5_W2, UR5_L1, UR5_L2, UR5_H1, UR5_H2 = 0.109, 0.082, 0.425, 0.392, 0.089, 0.095
UR5_M = np.array([[-1.0, 0, 0, UR5_L1 + UR5_L2], [0, 0, 1, UR5_W1 + UR5_W2],
                  [0, 1, 0, UR5_H1 - UR5_H2], [0, 0, 0, 1]])
UR5_SPACE_SCREWS = np.array([
    [0, 0, 1, 0, 0, 0],
    [0, 1, 0, -UR5_H1, 0, 0],
    [0, 1, 0, -UR5_H1, 0, UR5_L1],
    [0, 1, 0, -UR5_H1, 0, UR5_L1 + UR5_L2],
    [0, 0, -1, -UR5_W1, UR5_L1 + UR5_L2, 0],
    [0, 1, 0, UR5_H2 - UR5_H1, 0, UR5_L1 + UR5_L2],
], dtype=float)
#: Textbook result for theta = (0, -pi/2, 0, 0, pi/2, 0).
UR5_EXAMPLE_POSE = np.array([[0.0, -1, 0, 0.095], [1, 0, 0, 0.109], [0, 0, 1, 0.988],
                             [0, 0, 0, 1]])


def model_from_space_screws(screws: np.ndarray, home_pose: np.ndarray,
                            kinds=None) -> ArmModel:
    """Screws in a base frame with tip home pose M -> model in the tip-at-home frame."""
    to_reference = adjoint(invert_transform(home_pose))
    joints = []
    for i, screw in enumerate(screws):
        s = to_reference @ screw
        if kinds is not None and kinds[i] == 'prismatic':
            joints.append(Joint(f'j{i + 1}', 'prismatic', s[3:], np.zeros(3)))
        else:
            joints.append(Joint(f'j{i + 1}', 'revolute', s[:3], np.cross(s[:3], s[3:])))
    return ArmModel(tuple(joints))


def ur5() -> ArmModel:
    """Return the UR5 in its tool-at-home frame."""
    return model_from_space_screws(UR5_SPACE_SCREWS, UR5_M)


def prismatic_mix() -> ArmModel:
    """Build a 5-joint chain with two prismatic joints and non-zero home offsets."""
    joints = (
        Joint('base', 'revolute', np.array([0.0, 0.0, 1.0]), np.array([0.3, -0.2, 0.0]),
              home=0.4),
        Joint('lift', 'prismatic', np.array([0.0, 0.0, 1.0]), np.zeros(3), home=0.25),
        Joint('shoulder', 'revolute', np.array([0.0, 1.0, 0.0]), np.array([0.1, 0.0, 0.5])),
        Joint('reach', 'prismatic', np.array([0.6, 0.0, 0.8]), np.zeros(3), home=-0.1),
        Joint('wrist', 'revolute', np.array([0.0, 0.6, 0.8]), np.array([0.05, 0.0, 0.0]),
              home=-0.7),
    )
    return ArmModel(joints)


def one_joint() -> ArmModel:
    """Build a single revolute joint with a home offset (one group, two padding joints)."""
    return ArmModel((Joint('only', 'revolute', np.array([0.0, 0.6, 0.8]),
                           np.array([0.2, -0.1, 0.075]), home=0.9),))


MODELS = {
    'one_joint': one_joint,
    'ranger': lambda: ranger_mark1()[0],
    'seven_dof': lambda: seven_dof_arm()[0],
    'thesis_5_1': thesis_table_5_1_arm,
    'ur5': ur5,
    'prismatic_mix': prismatic_mix,
}


def random_positions(model: ArmModel, seed: int, count: int) -> np.ndarray:
    """Seeded positions within +-pi of home (prismatic within +-0.5 m)."""
    rng = np.random.default_rng(seed)
    span = np.array([math.pi if j.type == 'revolute' else 0.5 for j in model.joints])
    return model.home + rng.uniform(-1.0, 1.0, (count, model.dof)) * span


def mr_screws(model: ArmModel) -> np.ndarray:
    """Screws as Modern Robotics' Slist (6, n)."""
    return model.screws.T


def test_ur5_textbook_example():
    model = ur5()
    theta = np.array([0.0, -math.pi / 2, 0.0, 0.0, math.pi / 2, 0.0])
    np.testing.assert_allclose(UR5_M @ tip_pose_from_joints(model, theta), UR5_EXAMPLE_POSE,
                               atol=1e-12)
    np.testing.assert_allclose(UR5_M @ tip_pose_from_joints(model, theta[None])[0],
                               UR5_EXAMPLE_POSE, atol=1e-12)


def test_ur5_space_jacobian_matches_modern_robotics_in_its_base_frame():
    model = ur5()
    to_base = adjoint(UR5_M)
    for q in random_positions(model, 3, 10):
        np.testing.assert_allclose(to_base @ space_jacobian(model, q),
                                   mr.JacobianSpace(UR5_SPACE_SCREWS.T, q), atol=1e-12)


@pytest.mark.parametrize('name', sorted(MODELS))
def test_cross_check_with_modern_robotics(name):
    model = MODELS[name]()
    slist = mr_screws(model)
    q = random_positions(model, 7, 20)
    dq = q - model.home
    poses = tip_pose_from_joints(model, q)
    jacobians_s = space_jacobian(model, q)
    jacobians_b = body_jacobian(model, q)
    for k in range(len(q)):
        np.testing.assert_allclose(poses[k], mr.FKinSpace(np.eye(4), slist, dq[k]), atol=1e-12)
        np.testing.assert_allclose(poses[k], mr.FKinBody(np.eye(4), slist, dq[k]), atol=1e-12)
        np.testing.assert_allclose(jacobians_s[k], mr.JacobianSpace(slist, dq[k]), atol=1e-12)
        # Body screws equal space screws here because T(home) = I.
        np.testing.assert_allclose(jacobians_b[k], mr.JacobianBody(slist, dq[k]), atol=1e-12)


@pytest.mark.parametrize('name', sorted(MODELS))
def test_single_pose_equals_batched(name):
    model = MODELS[name]()
    q = random_positions(model, 11, 30)
    poses = tip_pose_from_joints(model, q)
    js = space_jacobian(model, q)
    jb = body_jacobian(model, q)
    assert poses.shape == (30, 4, 4) and js.shape == (30, 6, model.dof) == jb.shape
    for k in range(len(q)):
        np.testing.assert_allclose(tip_pose_from_joints(model, q[k]), poses[k], atol=1e-14)
        np.testing.assert_allclose(space_jacobian(model, q[k]), js[k], atol=1e-14)
        np.testing.assert_allclose(body_jacobian(model, q[k]), jb[k], atol=1e-14)
        pose, jacobian = chain_for(model).pose_and_space_jacobian(q[k])
        np.testing.assert_allclose(pose, poses[k], atol=1e-14)
        np.testing.assert_allclose(jacobian, js[k], atol=1e-14)


@pytest.mark.parametrize('name', sorted(MODELS))
def test_single_pose_tables_are_built_on_a_fresh_chains_first_single_pose_call(name):
    model = MODELS[name]()
    q = random_positions(model, 12, 2)
    batch = KinematicChain(model)
    poses, jacobians = batch.tip_pose(q), batch.space_jacobian(q)
    assert '_table4' not in vars(batch)            # batches alone never build them
    calls = {'tip_pose': lambda c: c.tip_pose(q[1]),
             'space_jacobian': lambda c: c.space_jacobian(q[1]),
             'body_jacobian': lambda c: c.body_jacobian(q[1]),
             'pose_and_space_jacobian': lambda c: c.pose_and_space_jacobian(q[1])}
    for label, call in calls.items():
        got = call(KinematicChain(model))
        if label == 'tip_pose':
            np.testing.assert_allclose(got, poses[1], atol=1e-14)
        elif label == 'space_jacobian':
            np.testing.assert_allclose(got, jacobians[1], atol=1e-14)
        elif label == 'pose_and_space_jacobian':
            np.testing.assert_allclose(got[0], poses[1], atol=1e-14)
            np.testing.assert_allclose(got[1], jacobians[1], atol=1e-14)
        else:
            np.testing.assert_allclose(got, body_jacobian(model, q)[1], atol=1e-14)
    with pytest.raises(AttributeError, match='no attribute'):
        batch.not_a_table


def test_batched_fk_across_chunk_boundaries(monkeypatch):
    model = ranger_mark1()[0]
    q = random_positions(model, 5, 50)
    reference = np.stack([tip_pose_from_joints(model, row) for row in q])
    monkeypatch.setattr(kinematics, 'BATCH_CHUNK', 7)
    np.testing.assert_allclose(tip_pose_from_joints(model, q), reference, atol=1e-14)
    np.testing.assert_allclose(space_jacobian(model, q)[13], space_jacobian(model, q[13]),
                               atol=1e-14)


def product_of_exponentials(model: ArmModel, q: np.ndarray) -> np.ndarray:
    """Independent FK: scipy's general matrix exponential of each twist matrix."""
    pose = np.eye(4)
    for screw, dq in zip(model.screws, q - model.home):
        twist = np.zeros((4, 4))
        twist[:3, :3] = skew(screw[:3])
        twist[:3, 3] = screw[3:]
        pose = pose @ expm(twist * dq)
    return pose


@pytest.mark.parametrize('name', sorted(MODELS))
def test_fk_equals_general_matrix_exponential(name):
    model = MODELS[name]()
    for q in random_positions(model, 2, 5):
        np.testing.assert_allclose(tip_pose_from_joints(model, q),
                                   product_of_exponentials(model, q), atol=1e-12)


def vee(matrix: np.ndarray) -> np.ndarray:
    """se(3) 4x4 matrix -> twist [w; v]."""
    return np.array([matrix[2, 1], matrix[0, 2], matrix[1, 0], *matrix[:3, 3]])


@pytest.mark.parametrize('name', sorted(MODELS))
def test_jacobians_equal_central_finite_differences(name):
    model = MODELS[name]()
    step = 1e-6
    for q in random_positions(model, 13, 5):
        pose = tip_pose_from_joints(model, q)
        inverse = invert_transform(pose)
        numeric_s = np.empty((6, model.dof))
        numeric_b = np.empty((6, model.dof))
        for i in range(model.dof):
            delta = np.zeros(model.dof)
            delta[i] = step
            derivative = (tip_pose_from_joints(model, q + delta)
                          - tip_pose_from_joints(model, q - delta)) / (2 * step)
            numeric_s[:, i] = vee(derivative @ inverse)
            numeric_b[:, i] = vee(inverse @ derivative)
        np.testing.assert_allclose(space_jacobian(model, q), numeric_s, atol=1e-8)
        np.testing.assert_allclose(body_jacobian(model, q), numeric_b, atol=1e-8)


@pytest.mark.parametrize('name', sorted(MODELS))
def test_home_pose_is_identity_and_first_column_is_first_screw(name):
    model = MODELS[name]()
    np.testing.assert_allclose(tip_pose_from_joints(model, model.home), np.eye(4), atol=1e-15)
    np.testing.assert_allclose(space_jacobian(model, model.home), model.screws.T, atol=1e-15)
    q = random_positions(model, 1, 1)[0]
    np.testing.assert_allclose(space_jacobian(model, q)[:, 0], model.screws[0], atol=1e-15)


def test_adjoint_and_exponential_identities():
    rng = np.random.default_rng(4)
    model = ranger_mark1()[0]
    for _ in range(10):
        a = tip_pose_from_joints(model, random_positions(model, int(rng.integers(1000)), 1)[0])
        b = tip_pose_from_joints(model, random_positions(model, int(rng.integers(1000)), 1)[0])
        np.testing.assert_allclose(adjoint(a @ b), adjoint(a) @ adjoint(b), atol=1e-12)
        np.testing.assert_allclose(adjoint(invert_transform(a)), np.linalg.inv(adjoint(a)),
                                   atol=1e-12)
        screw = model.screws[int(rng.integers(model.dof))]
        theta = float(rng.uniform(-3, 3))
        # exp([Ad_X S] theta) = X exp([S] theta) X^-1
        np.testing.assert_allclose(exp_twist(adjoint(a) @ screw, theta),
                                   a @ exp_twist(screw, theta) @ invert_transform(a), atol=1e-12)
        # Body Jacobian = Ad(T^-1) space Jacobian.
        q = random_positions(model, int(rng.integers(1000)), 1)[0]
        np.testing.assert_allclose(
            body_jacobian(model, q),
            adjoint(invert_transform(tip_pose_from_joints(model, q))) @ space_jacobian(model, q),
            atol=1e-12)


def test_single_prismatic_joint_translates_along_its_axis():
    axis = np.array([0.6, 0.0, 0.8])
    model = ArmModel((Joint('slide', 'prismatic', axis, np.zeros(3), home=0.2),))
    pose = tip_pose_from_joints(model, [0.7])
    np.testing.assert_allclose(pose[:3, :3], np.eye(3), atol=0)
    np.testing.assert_allclose(pose[:3, 3], 0.5 * axis, atol=1e-15)
    np.testing.assert_allclose(space_jacobian(model, [0.7])[:, 0], [0, 0, 0, *axis])


def test_shape_errors_and_cache():
    model = ranger_mark1()[0]
    for bad in ([0.0] * 5, np.zeros((2, 3, 6)), np.zeros((4, 7))):
        with pytest.raises(ShapeError, match='positions'):
            tip_pose_from_joints(model, bad)
        with pytest.raises(ShapeError, match='positions'):
            space_jacobian(model, bad)
    with pytest.raises(ShapeError, match='model'):
        KinematicChain('not a model')
    assert chain_for(model) is chain_for(model)
    other = thesis_table_5_1_arm()
    assert chain_for(other) is not chain_for(model)
    assert chain_for(other).dof == 5


def test_thesis_table_5_1_arm_reproduces_its_screws():
    # Thesis table 5.1: s_hat columns and s0 columns (metres) in the reference frame.
    axes = np.array([[0, 1, 0, 0, 0], [1, 0, 0, 1, 0], [0, 0, 1, 0, 1]], dtype=float).T
    points = np.array([[1.2, 0, 0.7, 0.6, 0.3], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]]).T
    model = thesis_table_5_1_arm()
    np.testing.assert_array_equal(np.stack([j.axis for j in model.joints]), axes)
    np.testing.assert_array_equal(np.stack([j.point for j in model.joints]), points)
    expected = np.hstack([axes, np.cross(points, axes)])    # v = s0 x s = -s x s0
    np.testing.assert_allclose(model.screws, expected, atol=0)
    # The thesis appendix-E simulation builds s0 from the link lengths r = [.2 .3 .1 .3 .3].
    r = np.array([0.2, 0.3, 0.1, 0.3, 0.3])
    np.testing.assert_allclose(points[[0, 2, 3, 4], 0], [r.sum(), r[2:].sum(), r[3:].sum(),
                                                         r[4]])


# ---------------------------------------------------------------------------------------------
# Link sketch (thesis appendix B)

def test_sketch_points_of_ranger_are_the_modified_dh_origins():
    # In Craig's modified DH, frame i's origin is where the common normal of axes i and i+1
    # meets axis i: an independent reference for the common-normal sketch.
    model, base_to_reference = ranger_mark1()
    frames = dh_frames(RANGER_MARK1_DH, RANGER_MARK1_HOME)
    sketch = link_sketch(model)
    in_base = sketch.axis_points @ base_to_reference[:3, :3].T + base_to_reference[:3, 3]
    for i in (0, 2, 3, 4):   # joints whose next axis is not parallel
        np.testing.assert_allclose(in_base[i], frames[i, :3, 3], atol=1e-12)
    np.testing.assert_allclose(sketch.points[-1], np.zeros(3), atol=1e-15)
    assert sketch.labels[-1] == 'tip'
    assert len(sketch.points) == len(sketch.labels)


def test_sketch_segments_are_perpendicular_to_the_axes_they_leave_and_reach():
    model = ranger_mark1()[0]
    q = random_positions(model, 9, 1)[0]
    sketch = link_sketch(model, q)
    jacobian = space_jacobian(model, q)
    for i in range(model.dof):
        w, v = jacobian[:3, i], jacobian[3:, i]
        # every axis point lies on the moved axis: (p x w) == v
        np.testing.assert_allclose(np.cross(sketch.axis_points[i], w), v, atol=1e-12)
        np.testing.assert_allclose(sketch.axes[i], w, atol=1e-15)
    # Each link segment leaves joint i's axis and reaches joint i+1's axis at right angles
    # (the common normal), or, for parallel axes, reaches the next axis at a right angle.
    index = {label: k for k, label in enumerate(sketch.labels)}
    for i in range(model.dof - 1):
        start = sketch.points[index[f'{model.names[i]} (to next)']]
        arrive = sketch.points[index.get(f'{model.names[i + 1]} (from previous)',
                                         index[f'{model.names[i + 1]} (to next)'])]
        link = arrive - start
        assert abs(link @ sketch.axes[i + 1]) < 1e-12
        if np.linalg.norm(np.cross(sketch.axes[i], sketch.axes[i + 1])) > 1e-6:
            assert abs(link @ sketch.axes[i]) < 1e-12
        np.testing.assert_allclose(np.cross(arrive, sketch.axes[i + 1]),
                                   jacobian[3:, i + 1], atol=1e-12)


def test_thesis_method_is_the_appendix_b_projection_chain():
    model = thesis_table_5_1_arm()
    sketch = link_sketch(model, method='thesis')
    # Figure 5.1 arm: every joint point on the x axis at the tabulated s0.
    np.testing.assert_allclose(sketch.axis_points[:, 0], [1.2, 1.2, 0.7, 0.6, 0.3], atol=1e-15)
    for i in range(1, model.dof):
        previous, point = sketch.axis_points[i - 1], sketch.axis_points[i]
        assert abs((point - previous) @ sketch.axes[i]) < 1e-12     # equation B.5
    with pytest.raises(ModelError, match='method'):
        link_sketch(model, method='dh')


def test_common_normal_feet():
    feet = common_normal_feet([0, 0, 0], [1, 0, 0], [0, 2, 5], [0, 0, 1])
    np.testing.assert_allclose(feet[0], [0, 0, 0])
    np.testing.assert_allclose(feet[1], [0, 2, 0])
    assert common_normal_feet([0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0]) is None
    np.testing.assert_allclose(project_point_onto_line([1, 1, 1], [0, 0, 0], [0, 0, 2]),
                               [0, 0, 1])


def test_sketch_handles_prismatic_joints():
    model = prismatic_mix()
    sketch = link_sketch(model, random_positions(model, 3, 1)[0])
    assert np.all(np.isfinite(sketch.points))
    assert sketch.axis_points.shape == (model.dof, 3)


def test_quaternion_from_matrix_matches_scipy_on_every_branch() -> None:
    rng = np.random.default_rng(21)
    # Random rotations, plus half turns about x, y, z and near them (the trace <= 0 branches).
    rotations = list(Rotation.random(200, random_state=5).as_matrix())
    for axis in np.eye(3):
        for angle in (math.pi, math.pi - 1e-3, -math.pi + 0.2):
            tilt = axis + 0.05 * rng.normal(size=3)
            rotations.append(Rotation.from_rotvec(angle * tilt / np.linalg.norm(tilt)).as_matrix())
    rotations = np.asarray(rotations)
    expected = Rotation.from_matrix(rotations).as_quat()  # x, y, z, w like ROS
    expected[expected[:, 3] < 0] *= -1.0
    got = quaternion_from_matrix(rotations)
    np.testing.assert_allclose(got, expected, atol=1e-12)
    assert np.all(got[:, 3] >= 0.0)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(quaternion_from_matrix(rotations[0]), got[0], atol=0)
    np.testing.assert_allclose(matrix_from_quaternion(got), rotations, atol=1e-12)
    assert quaternion_from_matrix(rotations[:200].reshape(5, 40, 3, 3)).shape == (5, 40, 4)


def test_rotation_vector_is_the_inverse_of_the_exponential_near_zero_generic_and_pi():
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(400, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([rng.uniform(0.0, math.pi, 394),
                             [0.0, 1e-9, 1e-5, math.pi - 1e-9, math.pi - 1e-5, math.pi]])
    rotvecs = axes * angles[:, None]
    matrices = Rotation.from_rotvec(rotvecs).as_matrix()
    got = rotation_vector_from_matrix(matrices)
    # Equal up to the sign ambiguity at exactly pi (r and -r are the same rotation).
    same = np.minimum(np.linalg.norm(got - rotvecs, axis=1), np.linalg.norm(got + rotvecs, axis=1))
    assert same.max() < 1e-7
    np.testing.assert_allclose(Rotation.from_rotvec(got).as_matrix(), matrices, atol=1e-12)
    assert rotation_vector_from_matrix(np.eye(3)).tolist() == [0.0, 0.0, 0.0]


def test_matrix_from_rotation_vector_matches_scipy_and_undoes_the_log():
    rng = np.random.default_rng(11)
    rotvecs = rng.normal(size=(200, 3)) * rng.uniform(0.0, 1.0, size=(200, 1))
    for rotvec in rotvecs:
        matrix = matrix_from_rotation_vector(rotvec)
        np.testing.assert_allclose(matrix, Rotation.from_rotvec(rotvec).as_matrix(), atol=1e-14)
        np.testing.assert_allclose(rotation_vector_from_matrix(matrix), rotvec, atol=1e-12)
    assert matrix_from_rotation_vector(np.zeros(3)).tolist() == np.eye(3).tolist()


@pytest.mark.parametrize('shape', [(3,), (6, 3), (2, 5, 3)])
def test_cross_is_numpys_cross_product_to_the_bit(shape):
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=shape), rng.normal(size=shape)
    got = cross(a, b)
    assert got.shape == shape
    np.testing.assert_array_equal(got, np.cross(a, b))
    np.testing.assert_allclose(np.sum(got * a, axis=-1), 0.0, atol=1e-12)

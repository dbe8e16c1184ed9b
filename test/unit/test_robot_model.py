"""The HRP-2-like model against the published figures, and Pinocchio vs MuJoCo."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from hrp2_description import urdf_generator
from hrp2_description.joint_names import FRAME_NAMES, JOINT_NAMES, UnknownName, joint_index
from hrp2_description.mujoco_scene import (
    CLEAR_OF_TOES_X, SCENARIOS, SceneError, SceneSpec, build_mujoco_scene, default_scene)
from hrp2_description.quaternion import (
    level_yaw, matrix_to_quat_xyzw, quat_xyzw_to_matrix, rotation_vectors_between,
    wxyz_to_xyzw, xyzw_to_wxyz)
from hrp2_description.robot_model import (
    configuration, frame_id, half_sitting_q, joint_q_indices, load_pinocchio_model,
    robot_geometry, urdf_path)


@pytest.fixture(scope='module')
def model():
    return load_pinocchio_model()


def test_shipped_urdf_is_the_generator_output():
    assert urdf_path().read_text() == urdf_generator.generate()


def test_thirty_named_joints_with_limits(model):
    assert model.nq == 37 and model.nv == 36
    assert sorted(model.names[2:]) == sorted(JOINT_NAMES)  # names[0] universe, [1] free-flyer
    lo = model.lowerPositionLimit[joint_q_indices(model)]
    hi = model.upperPositionLimit[joint_q_indices(model)]
    deg = np.degrees
    assert deg(lo[joint_index('r_hip_pitch')]) == pytest.approx(-125, abs=1e-3)
    assert deg(hi[joint_index('r_knee')]) == pytest.approx(150, abs=1e-3)
    assert deg(lo[joint_index('r_shoulder_roll')]) == pytest.approx(-95, abs=1e-3)
    # left side mirrors roll and yaw
    assert deg(lo[joint_index('l_hip_roll')]) == pytest.approx(-20, abs=1e-3)
    assert deg(hi[joint_index('l_hip_roll')]) == pytest.approx(35, abs=1e-3)
    assert deg(hi[joint_index('l_shoulder_roll')]) == pytest.approx(95, abs=1e-3)
    assert deg(lo[joint_index('chest_pitch')]) == pytest.approx(-5, abs=1e-3)


def test_published_figures(model):
    data = model.createData()
    q = half_sitting_q(model)
    pin.framesForwardKinematics(model, data, q)
    mass = sum(inertia.mass for inertia in model.inertias)
    assert mass == pytest.approx(58.0, abs=0.5)                  # Kaneko 2004
    sole_z = data.oMf[frame_id(model, 'l_sole')].translation[2]
    assert sole_z == pytest.approx(0.0, abs=1e-9)
    assert q[2] == pytest.approx(0.6487, abs=0.002)               # waist height
    com = pin.centerOfMass(model, data, q)
    assert com[2] == pytest.approx(0.8077, abs=0.02)              # CoM height
    # standing height: highest geom corner above the soles, straight legs, arms down
    mj = build_mujoco_scene(default_scene('stand'))
    d = mujoco.MjData(mj)
    mujoco.mj_kinematics(mj, d)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    top = max((d.geom_xpos[g] + (corners * mj.geom_size[g]) @ d.geom_xmat[g].reshape(3, 3).T)
              [:, 2].max() for g in range(mj.ngeom) if mj.geom(g).name != 'floor')
    sole = d.xpos[mj.body('l_sole').id][2]
    assert top - sole == pytest.approx(1.54, abs=0.01)


def test_geometry_is_read_from_the_urdf():
    g = robot_geometry()
    assert (g.thigh_length, g.shank_length, g.ankle_to_sole) == pytest.approx((0.3, 0.3, 0.105))
    assert g.hip_offset_y == pytest.approx(0.095)
    assert (g.foot_front, g.foot_back) == pytest.approx((0.130, 0.100))
    assert (g.foot_inner, g.foot_outer) == pytest.approx((0.056, 0.075))
    assert g.total_mass == pytest.approx(58.0, abs=0.5)


def test_unknown_frame_lists_valid_names(model):
    with pytest.raises(UnknownName, match='l_sole'):
        frame_id(model, 'left_foot')


def test_hands_reach_the_sides_of_a_box():
    """Both grippers on the side faces of a 0.35 m wide box at 0.62 m, palms facing it."""
    from hrp2_tasks.plan_builder import grasp_poses
    box_x = 0.36  # the pivot scenario's box centre
    left, right = grasp_poses(box_x, 0.35, 0.62)  # least squares within the joint limits
    assert np.allclose(left[:3], [box_x, 0.175, 0.62], atol=0.005), left
    assert np.allclose(right[:3], [box_x, -0.175, 0.62], atol=0.005), right
    for pose in (left, right):
        palm_normal = quat_xyzw_to_matrix(pose[3:])[:, 1]
        assert abs(palm_normal[1]) > 0.99  # the gripper y axis is the world y axis


def test_the_grasp_ik_jacobian_is_the_residual_s_derivative():
    """The analytic Jacobian of the grasp IK against central differences of its residual,
    at half-sitting and at a random configuration within the limits."""
    from hrp2_tasks.plan_builder import GraspIK
    ik = GraspIK(0.36, 0.35, 0.62, 0.02)
    rng = np.random.default_rng(7)
    for x in (ik.q0[ik.idx], rng.uniform(ik.lower, ik.upper)):
        h = 1e-6
        numeric = np.stack([(ik.residual(x + h * e) - ik.residual(x - h * e)) / (2 * h)
                            for e in np.eye(len(x))], axis=1)
        analytic = ik.jacobian(x)
        assert analytic.shape == numeric.shape == (23, 13)
        assert np.abs(analytic - numeric).max() < 1e-6, np.abs(analytic - numeric).max()


def test_quaternion_conversions_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        assert np.allclose(wxyz_to_xyzw(xyzw_to_wxyz(q)), q)
        r = quat_xyzw_to_matrix(q)
        assert np.allclose(r @ r.T, np.eye(3))
        back = matrix_to_quat_xyzw(r)
        assert np.allclose(back, q) or np.allclose(back, -q)
        assert np.allclose(r, pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix())


def test_rotation_vectors_between_orientations_are_pinocchio_s_logarithms():
    """Batched R_a log3(R_aᵀ R_b) (the controller's feed-forward twists): small steps as in
    a plan, large ones, either sign of a quaternion, slightly non-unit ones."""
    rng = np.random.default_rng(5)
    a = rng.normal(size=(200, 4))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b, expected = [], []
    for i, qa in enumerate(a):
        ra = quat_xyzw_to_matrix(qa)
        step = rng.normal(size=3) * (1e-4 if i % 2 else 1.0)
        rb = pin.exp3(step) @ ra
        qb = matrix_to_quat_xyzw(rb) * (-1.0 if i % 3 == 0 else 1.0) * (1.0 + 1e-9 * (i % 5))
        b.append(qb)
        expected.append(ra @ pin.log3(ra.T @ rb))
    assert np.allclose(rotation_vectors_between(a, np.array(b)), expected, rtol=0, atol=1e-9)
    assert np.allclose(rotation_vectors_between(a, a), 0.0, atol=1e-15)


def test_pinocchio_and_mujoco_agree(model):
    """World poses of every named frame, the mass and the CoM, 100 random configurations."""
    mj = build_mujoco_scene(default_scene('stand'))
    d = mujoco.MjData(mj)
    pdata = model.createData()
    rng = np.random.default_rng(7)
    qidx = joint_q_indices(model)
    lo, hi = model.lowerPositionLimit[qidx], model.upperPositionLimit[qidx]
    mj_joint = [mj.joint(n).qposadr[0] for n in JOINT_NAMES]
    assert mj.body_subtreemass[mj.body('base_link').id] == pytest.approx(
        sum(i.mass for i in model.inertias), abs=1e-9)
    for _ in range(100):
        joints = rng.uniform(lo, hi)
        base = rng.normal(size=3)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        q = configuration(model, joints, base, quat)
        d.qpos[:3] = base
        d.qpos[3:7] = xyzw_to_wxyz(quat)
        d.qpos[mj_joint] = joints
        mujoco.mj_kinematics(mj, d)
        mujoco.mj_comPos(mj, d)
        pin.framesForwardKinematics(model, pdata, q)
        for name in FRAME_NAMES:
            oMf = pdata.oMf[frame_id(model, name)]
            body = mj.body(name).id
            assert np.allclose(oMf.translation, d.xpos[body], atol=1e-6), name
            assert np.allclose(oMf.rotation, d.xmat[body].reshape(3, 3), atol=1e-6), name
        com = pin.centerOfMass(model, pdata, q)
        assert np.allclose(com, d.subtree_com[mj.body('base_link').id], atol=1e-6)


def test_every_scenario_compiles_and_bad_scenes_are_refused():
    for scenario in SCENARIOS:
        build_mujoco_scene(default_scene(scenario))
    with pytest.raises(SceneError, match='valid: stand, stepover, pivot'):
        default_scene('dance')
    bad = default_scene('stepover')
    import dataclasses
    with pytest.raises(SceneError, match='obstacle.height'):
        build_mujoco_scene(dataclasses.replace(
            bad, obstacle=dataclasses.replace(bad.obstacle, height=-0.1)))
    with pytest.raises(SceneError, match='must be finite'):
        build_mujoco_scene(dataclasses.replace(
            bad, obstacle=dataclasses.replace(bad.obstacle, depth=float('nan'))))
    with pytest.raises(SceneError, match='needs an object'):
        build_mujoco_scene(SceneSpec('pivot'))
    with pytest.raises(SceneError, match=r'obstacle.depth = 1e\+300; valid: 0.005 to 1'):
        build_mujoco_scene(dataclasses.replace(
            bad, obstacle=dataclasses.replace(bad.obstacle, depth=1e300)))
    pivot = default_scene('pivot')
    with pytest.raises(SceneError, match=r'object.mass = 1e\+06; valid: 0.1 to 50'):
        build_mujoco_scene(dataclasses.replace(
            pivot, object=dataclasses.replace(pivot.object, mass=1e6)))
    # a box whose footprint reaches back over the feet, also when only its turn does so
    with pytest.raises(SceneError, match='over the feet'):
        build_mujoco_scene(dataclasses.replace(
            bad, obstacle=dataclasses.replace(bad.obstacle, x=0.2, depth=0.1)))
    with pytest.raises(SceneError, match='over the feet'):
        build_mujoco_scene(dataclasses.replace(
            bad, obstacle=dataclasses.replace(bad.obstacle, yaw=np.pi / 2)))   # 0.6 m wide


def test_boxes_clear_of_the_toes_are_clear_of_the_soles(model):
    """CLEAR_OF_TOES_X (the nearest a box may start) is at least 20 mm ahead of the soles'
    front edges in half-sitting, measured on the model's collision boxes."""
    import mujoco as mj
    scene = build_mujoco_scene(default_scene('stand'))
    data = mj.MjData(scene)
    mj.mj_forward(scene, data)
    front = []
    for name in ('l_sole_collision', 'r_sole_collision'):
        g = mj.mj_name2id(scene, mj.mjtObj.mjOBJ_GEOM, name)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        world = data.geom_xpos[g] + (corners * scene.geom_size[g]) @ \
            data.geom_xmat[g].reshape(3, 3).T
        front.append(world[:, 0].max())
    assert 0.10 < max(front) <= CLEAR_OF_TOES_X - 0.02, front


def test_level_yaw_takes_only_level_unit_quaternions():
    half = np.sin(0.3 / 2), np.cos(0.3 / 2)
    assert level_yaw((0.0, 0.0, half[0], half[1])) == pytest.approx(0.3)
    assert level_yaw((0.0, 0.0, 0.0, 1.0)) == 0.0
    for q, words in (((0.0, 0.0, 0.0, 0.0), 'length 0'), ((0, 0, 0, 2.0), 'length 2'),
                     ((np.nan, 0, 0, 1), 'not a finite'), ((0.1, 0, 0, 0.995), 'tilts by 11'),
                     ((0, 0, 1), 'not a finite')):
        with pytest.raises(ValueError, match=words):
            level_yaw(q)


@pytest.mark.parametrize('joint', ['knee', 'ankle'])
def test_knee_and_ankle_are_solid_at_every_bend(joint):
    """Every point within 40 mm of the knee (ankle) joint lies inside one of the leg's
    collision outlines, for every bend of the joint across its range: the sagittal model
    (planner and database) and MuJoCo use these boxes, so neither can pass a box through a
    joint. Without the covers, the thigh and shank boxes leave 30 mm at each end."""
    import math

    from feasibility_service.sagittal_model import build_sagittal_model, leg_from_hip, leg_polygons
    from feasibility_service.signed_area import signed_area
    m = build_sagittal_model()
    lo, hi = m.knee_limits if joint == 'knee' else m.ankle_limits
    for bend in np.linspace(lo, hi, 25):
        knee, ankle = (bend, 0.0) if joint == 'knee' else (0.6, bend)
        leg = leg_from_hip(m, (0.0, 0.6), -0.3, knee, ankle)
        centre = leg.knee_point if joint == 'knee' else leg.ankle
        polygons = list(leg_polygons(m, leg).values())
        for a in np.linspace(0.0, 2.0 * math.pi, 72, endpoint=False):
            p = (centre[0] + 0.04 * math.cos(a), centre[1] + 0.04 * math.sin(a))
            assert any(all(signed_area(poly[i], poly[(i + 1) % 4], p) >= 0.0 for i in range(4))
                       for poly in polygons), (joint, bend, a)

"""The world of SPEC §1-2: compilation, FK, collision kinds, clearance, depth image."""

import warnings

import mujoco
import numpy as np
import pytest

from latentcgan.errors import InputError
from latentcgan.world.scene import (
    ENV_MARGIN,
    JOINT_LOWER,
    JOINT_UPPER,
    Condition,
    Scene,
    scale_joints,
    unscale_joints,
    validate_postures,
)

HOME = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])  # upright
THROUGH_BOARD = np.array([0.0, -0.5, 0.0, 0.0, 0.0, 0.0])  # forearm level with h = 0.55
FOLDED = np.array([0.0, -np.pi / 2, np.pi, 0.0, 0.0, 0.0])  # forearm folded onto the upper arm
INTO_FLOOR = np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.0])  # upper arm pointing down


def test_scene_compiles_without_warnings():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = Scene(Condition(0.6, -0.1, 0.5))
        scene.check(np.zeros((3, 6)))
    assert [str(w.message) for w in caught] == []
    assert scene.data.warning.number.sum() == 0
    # the shelf is the six panels, the robot only Menagerie's collision primitives
    names = [scene.model.geom(i).name for i in range(scene.model.ngeom)]
    assert sum(n.startswith("shelf_") for n in names) == 6
    robot_types = scene.model.geom_type[scene.robot_collision_geoms]
    allowed = {int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)}
    assert {int(t) for t in robot_types} <= allowed


def test_flange_stretches_along_plus_x_at_zero(scene):
    x, y, z = scene.flange_position(np.zeros(6))
    # UR5e reach a2 + a3 = 0.817 m along +x; y is the d4 + d6 = 0.233 m link offset
    assert x == pytest.approx(0.817, abs=0.01)
    assert abs(y) < 0.25
    assert z == pytest.approx(0.10 + 0.1625 - 0.0997, abs=0.01)
    # turning the base by +90 deg swings the arm to +y
    assert scene.flange_position(np.array([np.pi / 2, 0, 0, 0, 0, 0]))[1] > 0.75


def test_hand_picked_postures(scene):
    home = scene.check(HOME)
    assert not home.collision and home.clearance > 0.1
    board = scene.check(THROUGH_BOARD)
    assert board.shelf_collision and not board.self_collision and not board.env_collision
    folded = scene.check(FOLDED)
    assert folded.self_collision and not folded.shelf_collision and not folded.env_collision
    floor = scene.check(INTO_FLOOR)
    assert floor.env_collision and not floor.self_collision and not floor.shelf_collision
    assert scene.collides(np.stack([HOME, THROUGH_BOARD, FOLDED, INTO_FLOOR])).tolist() == [
        False,
        True,
        True,
        True,
    ]


def test_it_is_the_centre_board_that_blocks():
    scene = Scene(Condition(0.65, 0.0, 0.55))
    assert scene.check(THROUGH_BOARD).shelf_collision
    scene.set_condition(Condition(0.65, 0.0, 0.90))  # board raised out of the way
    assert not scene.check(THROUGH_BOARD).shelf_collision


def test_clearance_sign_and_monotonic_in_shelf_distance():
    # at q = 0 the wrist points into the lower compartment, towards the back panel
    scene = Scene(Condition(0.62, 0.0, 0.55))
    reach = np.zeros(6)
    values = []
    for x in (0.62, 0.66, 0.70, 0.74):
        scene.set_condition(Condition(x, 0.0, 0.55))
        values.append(float(scene.check(reach).clearance))
    assert values[0] < values[1] < 0 < values[2] < values[3] <= ENV_MARGIN
    # once clear of the panel, the clearance grows 1:1 with the shelf distance
    assert values[3] - values[2] == pytest.approx(0.04, abs=1e-6)
    assert scene.check(THROUGH_BOARD).clearance < 0
    # exact distance below the margin: agrees with MuJoCo's pairwise distance
    m, d = scene.model, scene.data
    scene.check(reach)
    shelf = np.flatnonzero(scene.geom_category == 2)
    ref = min(
        mujoco.mj_geomDistance(m, d, int(a), int(b), 1.0, np.zeros(6))
        for a in scene.robot_collision_geoms
        for b in shelf
    )
    assert float(scene.check(reach).clearance) == pytest.approx(min(ref, ENV_MARGIN), abs=1e-6)


def test_check_and_fast_collides_agree(scene):
    rng = np.random.default_rng(3)
    q = rng.uniform(JOINT_LOWER, JOINT_UPPER, size=(2000, 6))
    assert np.array_equal(scene.check(q).collision, scene.collides(q))


def test_the_hot_loops_write_the_joints_where_the_joint_addresses_say(scene):
    # collides/check write qpos through a slice (issue 23): the same entries as joint_qpos, so
    # the verdicts are those of MuJoCo's own per-posture loop written through the addresses
    assert isinstance(scene._qpos_at, slice)
    assert np.array_equal(np.arange(scene.model.nq)[scene._qpos_at], scene.joint_qpos)
    q = np.random.default_rng(4).uniform(JOINT_LOWER, JOINT_UPPER, size=(500, 6))
    m, d = scene._bool_model, scene._bool_data
    reference = np.empty(len(q), dtype=bool)
    for i, theta in enumerate(q):
        d.qpos[scene.joint_qpos] = theta
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        reference[i] = d.ncon > 0 and bool(d.contact.dist.min() < 0)
    assert 0 < reference.sum() < len(q)
    assert np.array_equal(scene.collides(q), reference)


def test_dense_path_check_finds_collision_between_waypoints(scene):
    # both ends free, the straight joint line between them passes through the centre board
    a = np.array([0.0, -1.2, 0.6, -1.0, 0.0, 0.0])
    b = np.array([0.0, -0.2, -0.6, -1.0, 0.0, 0.0])
    assert scene.is_free(a) and scene.is_free(b)
    assert scene.path_first_collision(np.stack([a, b])) == 0
    assert scene.path_is_free(np.stack([HOME, HOME + 0.05]))


def test_depth_image_shape_range_and_response():
    scene = Scene(Condition(0.65, 0.0, 0.55))
    base = scene.depth_image()
    assert base.shape == (60, 80) and base.dtype == np.float32
    assert 0.0 <= base.min() and base.max() <= 1.0
    assert (base < 1.0).mean() > 0.2  # the shelf fills a good part of the view
    for changed in (
        Condition(0.70, 0.0, 0.55),
        Condition(0.65, 0.1, 0.55),
        Condition(0.65, 0.0, 0.56),
    ):
        scene.set_condition(changed)
        assert np.abs(scene.depth_image() - base).max() > 0.01, changed
    # farther shelf -> larger normalised x
    scene.set_condition(Condition(0.70, 0.0, 0.55))
    assert scene.depth_image().mean() > base.mean()


def test_scaling_round_trip_and_validation():
    q = np.array([0.3, -1.0, 2.0, -3.0, 0.5, 1.0])
    assert np.allclose(unscale_joints(scale_joints(q)), q)
    assert np.allclose(scale_joints(JOINT_LOWER), 0) and np.allclose(scale_joints(JOINT_UPPER), 1)
    with pytest.raises(InputError, match="expected 6 joint angles"):
        validate_postures(np.zeros(5))
    with pytest.raises(InputError, match="shoulder_lift_joint is nan"):
        validate_postures([0, np.nan, 0, 0, 0, 0])
    with pytest.raises(InputError, match=r"shoulder_pan_joint = 2.0000 rad is outside"):
        validate_postures([2.0, 0, 0, 0, 0, 0])
    with pytest.raises(InputError, match="condition h=2.0 is outside"):
        Condition.parse("0.65,0,2.0")
    with pytest.raises(InputError, match="expected three numbers"):
        Condition.parse("0.65,0")

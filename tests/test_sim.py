"""KochScene and MujocoArm: stable physics, the Arm contract, one world frame everywhere."""

import mujoco
import numpy as np
import pytest

from jenkins_env.constants import BIN_S
from jenkins_env.kinematics import IKSolver, forward_kinematics
from jenkins_env.reach_plane import ReachPlane
from jenkins_env.sim import KochScene, MujocoArm


@pytest.fixture
def scene():
    with KochScene() as koch:
        yield koch


def test_two_seconds_of_random_in_range_controls_raise_no_warning(scene):
    rng = np.random.default_rng(0)
    arms = (scene.leader, scene.follower)
    for tick in range(round(2.0 / BIN_S)):
        if tick % 5 == 0:
            goals = [rng.uniform(arm.lower_limits, arm.upper_limits) for arm in arms]
        for arm, goal in zip(arms, goals, strict=True):
            sent = arm.send_targets(goal)
            assert np.all(sent >= arm.lower_limits) and np.all(sent <= arm.upper_limits)
        scene.tick()
    warnings = {
        mujoco.mjtWarning(i).name: int(n) for i, n in enumerate(scene.data.warning.number) if n
    }
    assert warnings == {}
    assert np.all(np.isfinite(scene.data.qpos)) and np.all(np.isfinite(scene.data.qvel))
    assert scene.time == pytest.approx(2.0)


def test_send_targets_clips_to_limits_and_step(scene):
    arm = scene.follower
    start = arm.targets
    sent = arm.send_targets(arm.upper_limits + 1.0)
    np.testing.assert_allclose(sent, np.minimum(start + arm.max_step, arm.upper_limits))
    ctrl = scene.data.ctrl[[scene.model.actuator(f"follower/{j}").id for j in arm.joint_names]]
    np.testing.assert_array_equal(ctrl, sent)
    with pytest.raises(ValueError, match="shape"):
        arm.send_targets(np.zeros(5))
    with pytest.raises(ValueError, match="not finite at elbow_flex"):
        arm.send_targets([0, 0, np.nan, 0, 0, 0])


def test_ticking_both_arms_advances_the_world_once(scene):
    scene.leader.tick()
    scene.follower.tick()
    assert scene.time == pytest.approx(BIN_S)
    scene.follower.tick()  # the leader has not ticked since: a new cycle
    assert scene.time == pytest.approx(2 * BIN_S)
    scene.leader.tick()  # catches up with the follower's cycle
    assert scene.time == pytest.approx(2 * BIN_S)
    scene.tick()  # the scene's own tick always advances the world
    scene.follower.tick()
    assert scene.time == pytest.approx(4 * BIN_S)


def test_reset_returns_home_and_clears_time(scene):
    home = scene.follower.home
    for _ in range(10):
        scene.follower.send_targets(scene.follower.upper_limits)
        scene.tick()
    scene.reset()
    assert scene.time == 0.0
    np.testing.assert_allclose(scene.follower.read_joints(), home)
    np.testing.assert_allclose(scene.follower.targets, home)
    q = scene.leader.home + np.array([0.1, 0.1, 0.1, 0.1, 0.1, -0.1])
    np.testing.assert_allclose(scene.leader.reset(q), q)


def test_world_frame_agrees_between_scene_standalone_and_kinematics(scene):
    standalone = MujocoArm.standalone("follower")
    q = scene.follower.home + np.array([0.3, -0.2, 0.1, 0.2, 0.5, -0.4])
    scene.follower.reset(q)
    standalone.reset(q)
    np.testing.assert_allclose(scene.follower.ee_position(), standalone.ee_position(), atol=1e-12)
    np.testing.assert_allclose(
        scene.follower.ee_position(), forward_kinematics("follower", q), atol=1e-12
    )


def test_home_puts_each_end_effector_at_its_reach_plane_origin(scene):
    for arm in (scene.leader, scene.follower):
        origin = ReachPlane.for_arm(arm.name).origin
        assert np.linalg.norm(arm.ee_position() - origin) < 1e-3
        np.testing.assert_allclose(scene.target(arm.name), origin)


def test_follower_tracks_an_ik_target_under_gravity(scene):
    plane = ReachPlane.for_arm("follower")
    target = plane.to_world([0.05, -0.04])
    q = IKSolver("follower").solve(target, scene.follower.read_joints()).q
    for _ in range(50):
        scene.follower.send_targets(q)
        scene.tick()
    # The servos' P control against gravity leaves a few millimetres of sag.
    assert np.linalg.norm(scene.follower.ee_position() - target) < 5e-3


def test_standalone_tick_steps_its_own_physics():
    arm = MujocoArm.standalone("leader")
    before = arm.read_joints()
    arm.send_targets(before + arm.max_step)
    arm.tick()
    assert arm.data.time == pytest.approx(BIN_S)
    assert not np.allclose(arm.read_joints(), before)


def test_set_target_moves_the_marker_and_rejects_bad_points(scene):
    scene.set_target([0.25, -0.2, 0.05])
    np.testing.assert_allclose(scene.target("follower"), [0.25, -0.2, 0.05])
    with pytest.raises(ValueError, match="finite"):
        scene.set_target([np.nan, 0, 0])
    with pytest.raises(KeyError, match="valid arms: follower, leader"):
        scene.set_target([0, 0, 0], arm="elbow")


def test_render_returns_rgb_from_a_named_camera(scene):
    with pytest.raises(KeyError, match="follower_top"):
        scene.render("ceiling")
    try:
        image = scene.render("overview", width=96, height=64)
    except Exception as error:  # no EGL on this machine
        pytest.skip(f"offscreen rendering unavailable: {error}")
    assert image.shape == (64, 96, 3) and image.dtype == np.uint8
    assert image.std() > 5


def test_unknown_arm_lists_valid_names():
    with pytest.raises(KeyError, match="valid arms: follower, leader"):
        MujocoArm.standalone("elbow")


def test_each_scene_gets_its_own_model_copy():
    first, second = KochScene(), KochScene()
    first.model.body_mass[first.model.body("follower/hand").id] = 1.0
    assert second.model.body_mass[second.model.body("follower/hand").id] == pytest.approx(0.03)

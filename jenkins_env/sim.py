"""The two Koch v1.1 arms simulated in MuJoCo: ``KochScene`` and ``MujocoArm``.

The models come from :mod:`jenkins_env.scene`. One control tick
(:data:`~jenkins_env.constants.BIN_S`) is :data:`~jenkins_env.constants.PHYSICS_SUBSTEPS`
MuJoCo steps of :data:`~jenkins_env.constants.PHYSICS_TIMESTEP_S`, checked when a model is
built.
"""

from __future__ import annotations

import mujoco
import numpy as np

from jenkins_env.arm import Arm, clip_to_step_and_limits, validate_joint_vector
from jenkins_env.constants import BIN_S, PHYSICS_SUBSTEPS
from jenkins_env.errors import unknown_name
from jenkins_env.scene import ARM_NAMES, arm_joints, check_arm_name, load_model, site_id

MAX_SPEED_RAD_S: dict[str, np.ndarray] = {
    # Datasheet no-load speeds: XL430-W250 57 rpm (11.1 V), XL330-M288 103 rpm, XL330-M077 383 rpm (5 V).
    "follower": np.array([57, 57, 103, 103, 103, 103]) * (2 * np.pi / 60),
    "leader": np.full(6, 383) * (2 * np.pi / 60),
}
"""Servo no-load speed per joint (rad/s); times ``BIN_S`` it bounds a joint target's step per tick."""


class _Physics:
    """One ``MjModel``/``MjData`` pair and its tick counter, shared by the arms in it."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.home_key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        self.ticks = 0

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data, nstep=PHYSICS_SUBSTEPS)
        # mj_step leaves positions of the state before its last integration; refresh them.
        mujoco.mj_kinematics(self.model, self.data)
        self.ticks += 1

    def reset(self) -> None:
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.home_key)
        mujoco.mj_forward(self.model, self.data)
        self.ticks = 0


class _OnPhysics:
    """``model`` and ``data`` of the physics an arm or a scene runs on (``self._physics``)."""

    _physics: _Physics

    @property
    def model(self) -> mujoco.MjModel:
        return self._physics.model

    @property
    def data(self) -> mujoco.MjData:
        return self._physics.data


def _copy_of(attribute: str, doc: str) -> property:
    """A read-only property that hands out a copy of ``attribute``, never the arm's own array."""
    return property(lambda self: getattr(self, attribute).copy(), doc=doc)


class MujocoArm(_OnPhysics, Arm):
    """A Koch v1.1 arm in MuJoCo, possibly sharing its physics with the other arm.

    Joint targets go to the position actuators (named like the joints). In a
    :class:`KochScene` the arms share one physics: ``tick()`` on an arm advances it by one 20 ms
    tick unless the other arm advanced it since this arm's last tick, so ticking both arms once
    per control cycle moves the world once; ``KochScene.tick()`` counts as a tick of both.
    """

    def __init__(self, physics: _Physics, name: str) -> None:
        self.name = check_arm_name(name)
        self._physics = physics
        model = physics.model
        joints = arm_joints(model, name)
        self._qpos_adr, self._dof_adr = joints.qpos_adr, joints.dof_adr
        self._act_ids = joints.actuator_ids
        self._lower, self._upper, self._home = joints.lower, joints.upper, joints.home
        self._max_step = MAX_SPEED_RAD_S[name] * BIN_S
        self._ee_site = site_id(model, name, "ee")
        self._targets = self._home.copy()
        self._ticks_seen = physics.ticks

    @classmethod
    def standalone(cls, name: str) -> MujocoArm:
        """One arm alone in its own physics (at its scene mount); ``tick()`` steps it."""
        physics = _Physics(load_model(name))
        physics.reset()
        return cls(physics, name)

    lower_limits = _copy_of("_lower", "Lowest joint angle of the model (rad), shape (6,).")
    upper_limits = _copy_of("_upper", "Highest joint angle of the model (rad), shape (6,).")
    max_step = _copy_of("_max_step", "Largest joint move in one 20 ms tick (rad), shape (6,).")
    home = _copy_of("_home", "Joint positions of the ``home`` keyframe (rad).")
    targets = _copy_of("_targets", "The joint targets last sent (rad).")

    def read_joints(self) -> np.ndarray:
        return self._physics.data.qpos[self._qpos_adr].copy()

    def clip_targets(self, targets: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """:meth:`Arm.clip_targets` on the arm's own bounds (no defensive copies)."""
        targets = validate_joint_vector(targets, "targets")
        return clip_to_step_and_limits(targets, previous, self._max_step, self._lower, self._upper)

    def send_targets(self, targets: np.ndarray) -> np.ndarray:
        sent = self.clip_targets(targets, self._targets)
        self._physics.data.ctrl[self._act_ids] = sent
        self._targets = sent
        return sent.copy()

    def tick(self) -> None:
        if self._ticks_seen == self._physics.ticks:
            self._physics.step()
        self._ticks_seen = self._physics.ticks

    def reset(self, qpos: np.ndarray | None = None) -> np.ndarray:
        q = self._home if qpos is None else validate_joint_vector(qpos, "qpos")
        q = np.clip(q, self._lower, self._upper)
        data = self._physics.data
        data.qpos[self._qpos_adr] = q
        data.qvel[self._dof_adr] = 0.0
        data.ctrl[self._act_ids] = q
        self._targets = q.copy()
        mujoco.mj_forward(self._physics.model, data)
        return self.read_joints()

    def ee_position(self) -> np.ndarray:
        """End-effector (site ``ee``) position in world metres, shape (3,)."""
        return self._physics.data.site_xpos[self._ee_site].copy()

    def _after_scene_reset(self) -> None:
        self._targets = self._physics.data.ctrl[self._act_ids].copy()
        self._ticks_seen = self._physics.ticks


class KochScene(_OnPhysics):
    """Leader and follower on one table in one MuJoCo physics (``scene.xml``).

    ``tick()`` advances one 20 ms control tick; ``set_target`` moves an arm's target marker;
    ``render`` draws a named camera offscreen (``MUJOCO_GL=egl``).
    """

    def __init__(self) -> None:
        self._physics = _Physics(load_model("scene"))
        self._physics.reset()
        self.leader = MujocoArm(self._physics, "leader")
        self.follower = MujocoArm(self._physics, "follower")
        model = self._physics.model
        self._target_mocap = {
            name: model.body_mocapid[model.body(f"{name}_target").id] for name in ARM_NAMES
        }
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}

    @property
    def time(self) -> float:
        """Simulated time since the last reset (s)."""
        return float(self._physics.data.time)

    def arm(self, name: str) -> MujocoArm:
        """The arm called ``"leader"`` or ``"follower"``."""
        return {"leader": self.leader, "follower": self.follower}[check_arm_name(name)]

    def tick(self) -> None:
        """Advance both arms by one control tick (``PHYSICS_SUBSTEPS`` MuJoCo steps)."""
        self._physics.step()
        self.leader._ticks_seen = self.follower._ticks_seen = self._physics.ticks

    def reset(self) -> None:
        """Both arms and the targets back to the ``home`` keyframe, time to zero."""
        self._physics.reset()
        self.leader._after_scene_reset()
        self.follower._after_scene_reset()

    def set_target(self, xyz, arm: str = "follower") -> None:
        """Move ``arm``'s target marker to ``xyz`` (world metres)."""
        point = np.asarray(xyz, dtype=float)
        if point.shape != (3,) or not np.isfinite(point).all():
            raise ValueError(f"target must be 3 finite numbers (x, y, z in m); got {xyz!r}")
        self._physics.data.mocap_pos[self._target_mocap[check_arm_name(arm)]] = point

    def target(self, arm: str = "follower") -> np.ndarray:
        """Position of ``arm``'s target marker (world metres)."""
        return self._physics.data.mocap_pos[self._target_mocap[check_arm_name(arm)]].copy()

    def camera_names(self) -> list[str]:
        return [self.model.camera(i).name for i in range(self.model.ncam)]

    def render(self, camera: str = "overview", width: int = 640, height: int = 480) -> np.ndarray:
        """Draw ``camera`` offscreen; an (height, width, 3) uint8 RGB image."""
        if camera not in self.camera_names():
            raise unknown_name("camera", camera, self.camera_names())
        renderer = self._renderers.get((width, height))
        if renderer is None:
            renderer = mujoco.Renderer(self.model, height=height, width=width)
            self._renderers[(width, height)] = renderer
        renderer.update_scene(self._physics.data, camera=camera)
        return renderer.render()

    def close(self) -> None:
        """Free the offscreen renderers."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __enter__(self) -> KochScene:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

"""Forward and inverse kinematics of the Koch v1.1 arms, in world metres.

Both run on private models of one arm at its scene mount (:func:`jenkins_env.scene.compose_arm`),
so they never touch a simulation's ``MjData`` and agree with ``MujocoArm.ee_position()``.

Inverse kinematics uses mink: a position-only ``FrameTask`` on the end-effector site, a
``PostureTask`` toward ``home`` (it picks the redundant directions: wrist attitude, roll and
gripper), a ``ConfigurationLimit`` and a ``VelocityLimit`` that bounds each iteration's joint
step, solved with daqp on mink's own ``Configuration``. One iteration is one differential-IK
step with ``dt = 1``, so the velocity limit reads as a step bound in radians per iteration.
Each iteration's quadratic program is ``mink.build_ik``'s, bit for bit (a test checks), with
what does not change between iterations computed once (:class:`_QuadraticProgram`), and
daqp solves it directly: the generic qpsolvers wrapper that ``mink.solve_ik`` goes through
costs more than the solve itself.
"""

from __future__ import annotations

import functools
import math
from ctypes import c_int
from dataclasses import dataclass

import daqp
import mink
import mujoco
import numpy as np

from jenkins_env.arm import validate_joint_vector
from jenkins_env.scene import arm_joints, check_arm_name, load_model, site_id


@dataclass(frozen=True)
class _ArmModel:
    name: str
    model: mujoco.MjModel
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    home: np.ndarray


@functools.cache
def _arm_model(arm_name: str) -> _ArmModel:
    model = load_model(check_arm_name(arm_name))
    joints = arm_joints(model, arm_name)
    return _ArmModel(
        name=arm_name,
        model=model,
        qpos_adr=joints.qpos_adr,
        dof_adr=joints.dof_adr,
        lower=joints.lower,
        upper=joints.upper,
        home=joints.home,
    )


def _check_point(xyz, what: str = "target") -> np.ndarray:
    point = np.asarray(xyz, dtype=float)
    if point.shape != (3,):
        raise ValueError(f"{what} must be (x, y, z) in metres, shape (3,); got shape {point.shape}")
    if not np.isfinite(point).all():
        raise ValueError(f"{what} must be finite; got {point.tolist()}")
    return point


def joint_limits(arm_name: str) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper joint limits (rad) of ``arm_name``, in ``JOINT_NAMES`` order."""
    arm = _arm_model(check_arm_name(arm_name))
    return arm.lower.copy(), arm.upper.copy()


def home_pose(arm_name: str) -> np.ndarray:
    """Joint positions (rad) of ``arm_name``'s ``home`` keyframe."""
    return _arm_model(check_arm_name(arm_name)).home.copy()


class _Kinematics:
    """A private ``MjData`` of one arm for FK and Jacobians."""

    def __init__(self, arm_name: str) -> None:
        self.arm = _arm_model(arm_name)
        self.data = mujoco.MjData(self.arm.model)

    def site_id(self, site: str) -> int:
        return site_id(self.arm.model, self.arm.name, site)

    def set_q(self, q) -> None:
        self.data.qpos[self.arm.qpos_adr] = validate_joint_vector(q, "q")
        mujoco.mj_kinematics(self.arm.model, self.data)


@functools.cache
def _kinematics(arm_name: str) -> _Kinematics:
    return _Kinematics(check_arm_name(arm_name))


def forward_kinematics(arm_name: str, q, site: str = "ee") -> np.ndarray:
    """Position (world metres, shape (3,)) of ``site`` on ``arm_name`` at joint angles ``q``."""
    kin = _kinematics(arm_name)
    site_id = kin.site_id(site)
    kin.set_q(q)
    return kin.data.site_xpos[site_id].copy()


def jacobian(arm_name: str, q, site: str = "ee") -> np.ndarray:
    """d(site position)/dq (m/rad), shape (3, 6), columns in ``JOINT_NAMES`` order."""
    kin = _kinematics(arm_name)
    site_id = kin.site_id(site)
    kin.set_q(q)
    mujoco.mj_comPos(kin.arm.model, kin.data)
    jacp = np.zeros((3, kin.arm.model.nv))
    mujoco.mj_jacSite(kin.arm.model, kin.data, jacp, None, site_id)
    return jacp[:, kin.arm.dof_adr]


@dataclass(frozen=True)
class IKConfig:
    """Inverse-kinematics settings (metres and radians)."""

    tolerance_m: float = 1e-4
    """Converged when the site is this close to the target."""
    max_iterations: int = 40
    posture_cost: float = 1e-3
    """Weight of the pull toward ``home`` (per rad) against the position error (per m)."""
    step_limit_rad: float = 0.4
    """Largest joint change in one iteration (the ``VelocityLimit`` at ``dt = 1``)."""
    damping: float = 1e-8
    """Levenberg-Marquardt damping of the QP (keeps steps finite near singularities)."""
    stall_m: float = 1e-7
    """Stop early when an iteration improves the residual by less than this."""

    def __post_init__(self) -> None:
        if not self.tolerance_m > 0 or self.max_iterations < 1 or not self.step_limit_rad > 0:
            raise ValueError(
                "IKConfig needs tolerance_m > 0, max_iterations >= 1 and step_limit_rad > 0; "
                f"got {self}"
            )
        if self.posture_cost < 0 or self.damping < 0 or self.stall_m < 0:
            raise ValueError(f"IKConfig costs, damping and stall_m must be >= 0; got {self}")


@dataclass(frozen=True)
class IKResult:
    """Joint angles (rad, shape (6,)), whether they reach the target, and by how much."""

    q: np.ndarray
    converged: bool
    residual_m: float
    iterations: int


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    """``|a - b|`` as ``np.linalg.norm`` computes it (the same bits), without its overhead."""
    d = a - b
    return math.sqrt(d @ d)


class _QuadraticProgram:
    """``mink.build_ik(configuration, [frame, posture], 1, damping, [position, velocity])``.

    Built as mink builds it, the same operations in the same order, but with the parts that
    do not depend on the joints made once: the posture task's weighted Jacobian, both
    limits' ``G`` and the velocity limit's ``h`` (``dt = 1``). Hinge and slide joints only.
    """

    def __init__(self, configuration, frame, posture, position_limit, velocity_limit, damping):
        model = configuration.model
        if np.any(model.jnt_type < int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ValueError("the IK quadratic program handles hinge and slide joints only")
        self.configuration, self.frame, self.posture = configuration, frame, posture
        self.position_limit, self.damping = position_limit, damping
        self.posture_jacobian = posture.cost[:, None] * posture.compute_jacobian(configuration)
        position = position_limit.compute_qp_inequalities(configuration, 1.0)
        velocity = velocity_limit.compute_qp_inequalities(configuration, 1.0)
        self.G = np.vstack([position.G, velocity.G])
        self.h = np.hstack([position.h, velocity.h])
        self.to_upper, self.from_lower = np.empty(model.nv), np.empty(model.nv)
        self.diagonal = np.diag_indices(model.nv)
        self.lower_bound = np.full(len(self.h), -1e30)
        self.sense = np.zeros(len(self.h), dtype=c_int)

    def build(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``H, c, G, h`` of ``min 1/2 dq^T H dq + c^T dq`` subject to ``G dq <= h``."""
        configuration, posture, limit = self.configuration, self.posture, self.position_limit
        frame_jacobian, frame_error, frame_mu = self.frame.compute_qp_residual(configuration)
        posture_error = posture.cost * (-posture.gain * posture.compute_error(configuration))
        posture_mu = posture.lm_damping * float(posture_error @ posture_error)
        weighted = np.concatenate((frame_jacobian, self.posture_jacobian))
        H = weighted.T @ weighted
        c = -(np.concatenate((frame_error, posture_error)) @ weighted)
        H[self.diagonal] += self.damping + (0.0 + frame_mu + posture_mu)
        q = configuration.q
        mujoco.mj_differentiatePos(limit.model, self.to_upper, 1.0, q, limit.upper)
        mujoco.mj_differentiatePos(limit.model, self.from_lower, 1.0, limit.lower, q)
        n = len(limit.indices)
        self.h[:n] = limit.gain * self.to_upper[limit.indices]
        self.h[n : 2 * n] = limit.gain * self.from_lower[limit.indices]
        return H, c, self.G, self.h

    def step(self) -> np.ndarray | None:
        """One differential-IK step (rad), or ``None`` if daqp finds no solution."""
        step, _, exitflag, _ = daqp.solve(*self.build(), self.lower_bound, self.sense)
        return step if exitflag > 0 else None


class IKSolver:
    """Position-only IK for one arm's site with mink (see the module docstring)."""

    def __init__(self, arm_name: str, site: str = "ee", config: IKConfig | None = None) -> None:
        self.arm_name = check_arm_name(arm_name)
        self.config = config or IKConfig()
        self._arm = _arm_model(arm_name)
        model = self._arm.model
        self._site_id = site_id(model, self.arm_name, site)
        self._configuration = mink.Configuration(model)
        self._frame = mink.FrameTask(
            model.site(self._site_id).name, "site", position_cost=1.0, orientation_cost=0.0
        )
        posture = mink.PostureTask(model, cost=self.config.posture_cost)
        q_home = model.qpos0.copy()
        q_home[self._arm.qpos_adr] = self._arm.home
        posture.set_target(q_home)
        self._tasks = [self._frame, posture]
        velocities = {model.joint(i).name: self.config.step_limit_rad for i in range(model.njnt)}
        self._limits = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, velocities)]
        self._program = _QuadraticProgram(
            self._configuration, self._frame, posture, *self._limits, self.config.damping
        )
        self._q = model.qpos0.copy()

    @property
    def home(self) -> np.ndarray:
        return self._arm.home.copy()

    def solve(self, target_xyz, q_init=None, max_iterations: int | None = None) -> IKResult:
        """Joint angles putting the site at ``target_xyz`` (world m), starting from ``q_init``.

        ``q_init`` (default ``home``) is clipped into the joint limits first. Unreachable
        targets return ``converged=False`` with the closest residual found.
        """
        target = _check_point(target_xyz)
        q0 = self._arm.home if q_init is None else validate_joint_vector(q_init, "q_init")
        iterations_allowed = (
            self.config.max_iterations if max_iterations is None else max_iterations
        )
        if iterations_allowed < 0:
            raise ValueError(f"max_iterations must be >= 0; got {max_iterations}")
        configuration = self._configuration
        self._q[self._arm.qpos_adr] = np.minimum(np.maximum(q0, self._arm.lower), self._arm.upper)
        configuration.update(self._q)
        site_xpos = configuration.data.site_xpos[self._site_id]
        residual = _distance(site_xpos, target)
        iterations = 0
        if residual > self.config.tolerance_m and iterations_allowed > 0:
            self._frame.set_target(mink.SE3.from_translation(target))
        while residual > self.config.tolerance_m and iterations < iterations_allowed:
            step = self._program.step()
            if step is None:
                break
            configuration.integrate_inplace(step, 1.0)
            iterations += 1
            previous, residual = residual, _distance(site_xpos, target)
            if previous - residual < self.config.stall_m:
                break
        return IKResult(
            q=configuration.data.qpos[self._arm.qpos_adr].copy(),
            converged=residual <= self.config.tolerance_m,
            residual_m=residual,
            iterations=iterations,
        )

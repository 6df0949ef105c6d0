"""The arms behind the env: hand-space commands -> reach plane -> mink IK -> joint targets -> tick.

A plant moves two arms, the follower (driven by the decoded cursor) and the leader (driven
along the intended path), and reports where their end effectors are, in world metres and
mapped back into hand space. :class:`SimPlant` is both arms in one MuJoCo scene;
:class:`HardwarePlant` is the real Koch arms on Dynamixel buses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jenkins_env.kinematics import IKSolver, forward_kinematics
from jenkins_env.reach_plane import ReachPlane, hand_to_robot, robot_to_hand

ARMS = ("follower", "leader")


@dataclass(frozen=True)
class ArmState:
    """One arm after a tick: joints (rad), end effector in world (m) and hand space (m)."""

    q: np.ndarray
    world: np.ndarray
    hand: np.ndarray
    ik_residual_m: float


def cursor_limit_m() -> float:
    """Half-width (hand m) of the square the cursor stays in: the follower's reach plane."""
    return float(robot_to_hand(ReachPlane.for_arm("follower").half_width))


class HandSpaceIK:
    """Hand-space positions of one arm's end effector <-> joint angles, warm-started IK."""

    def __init__(self, arm_name: str):
        self.arm_name = arm_name
        self.plane = ReachPlane.for_arm(arm_name)
        self.solver = IKSolver(arm_name)
        self.center_q = self.solver.solve(self.to_world(np.zeros(2))).q
        self.q = self.center_q.copy()
        self.residual_m = 0.0

    def to_world(self, hand_xy: np.ndarray) -> np.ndarray:
        return self.plane.to_world(hand_to_robot(np.asarray(hand_xy, dtype=float)))

    def to_hand(self, world_xyz: np.ndarray) -> np.ndarray:
        return robot_to_hand(self.plane.from_world(world_xyz))

    def reset(self) -> np.ndarray:
        self.q = self.center_q.copy()
        self.residual_m = 0.0
        return self.q.copy()

    def solve(self, hand_xy: np.ndarray) -> np.ndarray:
        """Joint targets (rad) that put the end effector at ``hand_xy``, from the last solution."""
        result = self.solver.solve(self.to_world(hand_xy), self.q)
        self.q, self.residual_m = result.q, result.residual_m
        return self.q.copy()


SETTLE_TICKS = 10
"""Ticks the arms hold the centre pose after a reset, so episodes start at rest (gravity sag)."""


class SimPlant:
    """Leader and follower in one :class:`jenkins_env.sim.KochScene`, starting at the centre, at rest."""

    def __init__(self):
        from jenkins_env.sim import KochScene

        self.scene = KochScene()
        self.ik = {name: HandSpaceIK(name) for name in ARMS}
        self.arms = {"follower": self.scene.follower, "leader": self.scene.leader}
        self.cursor_limit_m = cursor_limit_m()
        self._shown = None

    def reset(self) -> dict[str, ArmState]:
        self.scene.reset()
        for name in ARMS:
            self.arms[name].reset(self.ik[name].reset())
        for _ in range(SETTLE_TICKS):
            self.scene.tick()
        self._shown = None
        return self.states()

    def step(self, commands: dict[str, np.ndarray]) -> dict[str, ArmState]:
        """Send each arm to its hand-space command (m) and advance one 20 ms tick."""
        for name in ARMS:
            self.arms[name].send_targets(self.ik[name].solve(commands[name]))
        self.scene.tick()
        return self.states()

    def states(self) -> dict[str, ArmState]:
        out = {}
        for name in ARMS:
            world = self.arms[name].ee_position()
            out[name] = ArmState(
                q=self.arms[name].read_joints(),
                world=world,
                hand=self.ik[name].to_hand(world),
                ik_residual_m=self.ik[name].residual_m,
            )
        return out

    def show_target(self, hand_xy: np.ndarray) -> np.ndarray:
        """Put both arms' target markers at ``hand_xy``; return the follower's marker (world m)."""
        if self._shown is None or not np.array_equal(self._shown, hand_xy):
            for name in ARMS:
                self.scene.set_target(self.ik[name].to_world(hand_xy), arm=name)
            self._shown = np.array(hand_xy, dtype=float)
        return self.scene.target("follower")

    def render(self, camera: str = "overview") -> np.ndarray:
        return self.scene.render(camera=camera)

    def close(self) -> None:
        self.scene.close()


class HardwarePlant:
    """The real follower on its Dynamixel bus (``jenkins_env.hw.arm.DynamixelArm``).

    The follower moves to the IK solution of each cursor position; ``step`` waits for its
    20 ms tick. The leader of a real Koch pair is moved by a person (torque off), so it cannot
    show the simulated user's plan: its pose is computed (IK and forward kinematics of the
    plan) unless ``leader_port`` is given, in which case the real leader is read
    (``jenkins_env.hw.leader.LeaderArm``) and reported. Missing calibration paths default to
    those ``jenkins calibrate`` writes.
    """

    def __init__(
        self,
        follower_port,
        leader_port=None,
        follower_calibration=None,
        leader_calibration=None,
        latency_ms: float = 16.0,
    ):
        from jenkins_env.hw.arm import DynamixelArm
        from jenkins_env.hw.calibration import default_calibration_path
        from jenkins_env.hw.leader import LeaderArm

        self.ik = {name: HandSpaceIK(name) for name in ARMS}
        self.cursor_limit_m = cursor_limit_m()
        self.follower = DynamixelArm.connect(
            follower_port,
            follower_calibration or default_calibration_path("follower"),
            latency_ms=latency_ms,
        )
        self.leader = None
        try:
            if leader_port is not None:
                self.leader = LeaderArm.connect(
                    leader_port,
                    leader_calibration or default_calibration_path("leader"),
                    latency_ms=latency_ms,
                )
        except BaseException:
            self.follower.close()
            raise
        self._target_world = self.ik["follower"].to_world(np.zeros(2))

    def reset(self) -> dict[str, ArmState]:
        self.ik["leader"].reset()
        self.follower.reset(self.ik["follower"].reset())
        return self.states()

    def step(self, commands: dict[str, np.ndarray]) -> dict[str, ArmState]:
        self.follower.send_targets(self.ik["follower"].solve(commands["follower"]))
        self.ik["leader"].solve(commands["leader"])
        self.follower.tick()
        return self.states()

    def states(self) -> dict[str, ArmState]:
        joints = {
            "follower": self.follower.read_joints(),
            "leader": self.leader.read_joints()
            if self.leader is not None
            else self.ik["leader"].q.copy(),
        }
        out = {}
        for name, q in joints.items():
            world = forward_kinematics(name, q)
            out[name] = ArmState(q, world, self.ik[name].to_hand(world), self.ik[name].residual_m)
        return out

    def show_target(self, hand_xy: np.ndarray) -> np.ndarray:
        self._target_world = self.ik["follower"].to_world(hand_xy)
        return self._target_world.copy()

    def render(self, camera: str = "overview") -> np.ndarray:
        raise ValueError(
            "render_mode='rgb_array' needs backend='sim'; the hardware backend has no camera"
        )

    def close(self) -> None:
        if self.leader is not None:
            self.leader.close()
        self.follower.close()

"""The arms behind the env: hand-space commands -> reach plane -> mink IK -> joint targets -> tick.

A plant moves two arms, the follower (driven by the decoded cursor) and the leader (driven
along the intended path), and reports where their end effectors are, in world metres and
mapped back into hand space. :class:`SimPlant` is both arms in one MuJoCo scene;
:class:`HardwarePlant` is the real Koch arms on Dynamixel buses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jenkins_env.hw.control_table import DEFAULT_BAUDRATE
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
    """The real follower on its Dynamixel bus (``jenkins_env.hw.follower.DynamixelArm``), and the leader.

    The follower moves to the IK solution of each cursor position; ``step`` waits for its
    20 ms tick (whose Sync Read of the present joints is the follower's state; with a leader,
    both arms' Sync Reads go out together right after the deadline). The leader of
    a real Koch pair is moved by a person (torque off), so it is never driven: with
    ``leader_port`` the real leader is read each tick (``jenkins_env.hw.leader.LeaderArm``)
    and reported, and the follower's gripper follows its trigger (``intention="live"``
    makes it the user's hand); without, its pose is the plan's (IK and forward kinematics,
    nothing moves). Missing calibration paths default to those ``jenkins calibrate``
    writes. :meth:`close` turns the follower's torque off, whatever else fails.
    """

    def __init__(
        self,
        follower_port,
        leader_port=None,
        follower_calibration=None,
        leader_calibration=None,
        latency_ms: float = 16.0,
        baudrate: int = DEFAULT_BAUDRATE,
    ):
        from jenkins_env.hw.calibration import default_calibration_path
        from jenkins_env.hw.follower import DynamixelArm
        from jenkins_env.hw.leader import LeaderArm

        self.ik = {name: HandSpaceIK(name) for name in ARMS}
        self.cursor_limit_m = cursor_limit_m()
        bus = {"latency_ms": latency_ms, "baudrate": baudrate}
        self.follower = DynamixelArm.connect(
            follower_port, follower_calibration or default_calibration_path("follower"), **bus
        )
        self.leader = None
        try:
            if leader_port is not None:
                self.leader = LeaderArm.connect(
                    leader_port, leader_calibration or default_calibration_path("leader"), **bus
                )
        except BaseException:
            self.follower.close()
            raise
        self._leader_q = None
        self._first_tick = 0
        self._target_world = self.ik["follower"].to_world(np.zeros(2))

    def reset(self) -> dict[str, ArmState]:
        """Bring the follower to the centre pose (ticking until there); the leader stays put."""
        self.ik["leader"].reset()
        q = self.follower.reset(self.ik["follower"].reset())
        self._first_tick = len(self.follower.clock.work_s)
        return self.states(q)

    def step(self, commands: dict[str, np.ndarray]) -> dict[str, ArmState]:
        """Send the follower to its hand-space command (m) and wait for the tick."""
        targets = self.ik["follower"].solve(commands["follower"])
        if self.leader is not None:
            low, high = self.follower.lower_limits[-1], self.follower.upper_limits[-1]
            targets[-1] = low + self.leader.trigger(self._leader_q) * (high - low)
        else:
            self.ik["leader"].solve(commands["leader"])
        self.follower.send_targets(targets)
        if self.leader is None:
            self.follower.tick()
            return self.states(self.follower.last_joints)
        # The tick's check of the follower's bus is the Sync Read right after the deadline,
        # sent with the leader's: one round trip for both arms, both read at the same time.
        self.follower.tick(check=False)
        follower_q, self._leader_q = self.follower.read_joints_with(self.leader)
        self.follower.last_joints = follower_q
        return self.states(follower_q, self._leader_q)

    def states(
        self, follower_q: np.ndarray | None = None, leader_q: np.ndarray | None = None
    ) -> dict[str, ArmState]:
        """Both arms now; ``follower_q``, ``leader_q`` (rad) when their joints were just read."""
        if self.leader is not None:
            self._leader_q = self.leader.read_joints() if leader_q is None else leader_q
        joints = {
            "follower": self.follower.read_joints() if follower_q is None else follower_q,
            "leader": self.ik["leader"].q.copy() if self.leader is None else self._leader_q,
        }
        out = {}
        for name, q in joints.items():
            world = forward_kinematics(name, q)
            out[name] = ArmState(q, world, self.ik[name].to_hand(world), self.ik[name].residual_m)
        return out

    def timing(self) -> dict[str, float | int]:
        """The follower's tick timing since the last reset (``TickClock.stats``, ms)."""
        return self.follower.clock.stats(self._first_tick)

    def show_target(self, hand_xy: np.ndarray) -> np.ndarray:
        self._target_world = self.ik["follower"].to_world(hand_xy)
        return self._target_world.copy()

    def render(self, camera: str = "overview") -> np.ndarray:
        raise ValueError(
            "render_mode='rgb_array' needs backend='sim'; the hardware backend has no camera"
        )

    def close(self) -> None:
        """Torque off and close the follower, then close the leader."""
        try:
            self.follower.close()
        finally:
            if self.leader is not None:
                self.leader.close()

"""``JenkinsReach-v0``: centre-out reaching through a simulated brain-computer interface."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from jenkins_env.constants import BIN_S
from jenkins_env.envs.config import EnvConfig
from jenkins_env.envs.loop import ClosedLoop
from jenkins_env.envs.observation import CountWindow, observation_space


def load_env_encoder(config: EnvConfig):
    """The encoder named by ``config.encoder`` (a missing transformer falls back to analytic)."""
    from jenkins_env.encoders import load_encoder

    return load_encoder(config.encoder)


def action_space(config: EnvConfig) -> spaces.Box:
    limit = np.float32(config.action_limit)
    return spaces.Box(-limit, limit, shape=(2,), dtype=np.float32)


class JenkinsReachEnv(gym.Env):
    r"""
    ## Description
    A brain-computer-interface loop after *Project Jenkins* (Zahorodnii & Yanovsky, 2025). A
    simulated monkey, Jenkins, performs a centre-out reaching task: hold at the centre, a
    target appears in one of ``n_targets`` directions, a delay, the go cue, then reach and hold
    on the target. Its intended hand movement drives the *leader* Koch v1.1 arm (MuJoCo) and an
    encoder (the paper's transformer, or a fast analytic model) turns the planned velocity into
    synthetic motor-cortex spike counts of 192 units in 20 ms bins: the observation. The agent
    is the decoder: its action is a decoded hand velocity, integrated by the paper's leaky decay
    filter into a cursor, mapped onto the robot's reach plane, turned into joint targets by mink
    IK and sent to the *follower* arm, which MuJoCo steps for 20 ms. The task is solved when the
    follower's end effector holds on the target.

    One step is one 20 ms bin: ``action -> DecayIntegrator -> hand_to_robot ->
    ReachPlane.to_world -> IKSolver -> follower.send_targets -> tick -> task, reward ->
    intention plans the next bin -> encoder -> observation``.

    **The simulated user.** The intention's reference is a minimum-jerk reach from the centre to
    the target, starting one ``reaction_time_s`` after the go cue and lasting ``movement_s``.
    With ``intention="feedback"`` (default) the user re-plans every step from the follower's
    end-effector position (mapped into hand space) a movement that rejoins the reference with
    time constant ``feedback_tau_s``, and asks the cursor to make that movement from where the
    cursor is (planned cursor path ``p[t+k] = c[t] + plan[t+k] - f[t]``), so decoding errors
    the user sees get corrected. (Planning the cursor *onto* the re-planned positions instead
    would chase the arm's lag and gravity sag; moving it by the planned displacement lets the
    cursor absorb a steady cursor-to-arm offset, like integral action.) With
    ``intention="open_loop"`` the cursor path is the reference, whatever the follower does
    (the paper's leader-to-follower replay). Because the decay filter leaks toward the centre
    (``c[t+1] = decay * c[t] + v[t] * dt``), the *intended velocity* is the command that puts
    the filtered cursor on its path: ``v[t] = (p[t+1] - decay * c[t]) / dt`` (open loop:
    ``c = p``). Holding away from the centre therefore needs a steady outward command,
    ``(1 - decay) * distance / dt``, as with the paper's filter. The encoder sees that
    velocity and the 39 planned ones after it (its 40-bin look-ahead). With ``decay = 1`` the
    intended velocity equals the leader's velocity from forward kinematics
    (``info["leader_velocity"]``, reported at any decay). The leader is driven, by IK, along
    the planned cursor path: it shows where a perfect decoder would put the follower.
    Intended velocities are clipped to the action bounds. The cursor stays within the
    follower's reach plane (``+-0.16`` m of hand space per axis).

    ## Action Space
    ``Box(-action_limit, action_limit, (2,), float32)``, default ``action_limit=1.5``: the
    decoded hand velocity, the same quantity the shipped decoders output and
    ``info["intended_velocity"]`` holds. Finite values outside the bounds are clipped; NaN,
    infinite or wrongly shaped actions raise ``ValueError``.

    | Num | Action                         | Min           | Max          | Unit |
    |-----|--------------------------------|---------------|--------------|------|
    | 0   | hand velocity along x (right)  | -action_limit | action_limit | m/s  |
    | 1   | hand velocity along y (up)     | -action_limit | action_limit | m/s  |

    ## Observation Space
    The spike counts of the newest 20 ms bin, ``Box(0, 8, (n_units,), float32)`` (8 means 8
    or more), or the last K bins, oldest first, ``Box(0, 8, (K, n_units), float32)`` with
    ``obs_window=K`` (bins before the episode are zero). ``n_units`` is the encoder's (192 for
    the shipped encoders). Successive observations never share memory.

    | Num | Observation                       | Min | Max | Unit            |
    |-----|-----------------------------------|-----|-----|-----------------|
    | u   | threshold crossings of unit ``u`` | 0   | 8   | spikes per bin  |

    ## Rewards
    ``reward = distance + success + effort``, the terms returned in ``info["reward_terms"]``;
    the reward is exactly ``sum(info["reward_terms"].values())``.

    - *distance*: ``-distance_weight * |follower_ee - goal|`` (hand-space metres; the goal is
      the centre before the go cue and the target after it).
    - *success*: ``success_reward`` on the step the hold on the target completes, else 0.
    - *effort*: ``-effort_weight * |action|^2`` (m/s).

    ## Info
    | key | meaning |
    |-----|---------|
    | ``intended_velocity`` (2,) m/s | the user's command for the bin of this observation; the oracle's action |
    | ``leader_velocity`` (2,) m/s | the leader's end-effector velocity over the last step (FK, hand space) |
    | ``action`` (2,) m/s | the (clipped) action just applied; zeros after reset |
    | ``cursor`` (2,) m | the decay filter's position (hand space) |
    | ``target`` (2,) m | the target (hand space); the centre before it is shown |
    | ``target_world`` (3,) m | the follower's target marker (world) |
    | ``target_index`` int | the target's direction index (-1 for the tracking task) |
    | ``goal`` (2,) m | what the distance term measures to |
    | ``follower_ee``, ``leader_ee`` (2,) m | end effectors in hand space |
    | ``follower_ee_world``, ``leader_ee_world`` (3,) m | end effectors in world coordinates |
    | ``follower_q``, ``leader_q`` (6,) rad | joint angles, order ``jenkins_env.constants.JOINT_NAMES`` |
    | ``ik_residual_m`` float | the follower IK's distance from its target |
    | ``phase`` str | ``center_hold``, ``delay``, ``reach``, ``target_hold``, ``success`` |
    | ``on_target`` bool | follower within ``target_window_m`` of the target |
    | ``success``, ``is_success`` bool | the hold on the target has completed |
    | ``reward_terms`` dict | the named reward terms (zeros after reset) |
    | ``t`` s, ``step`` int | time and step since reset |

    ## Starting State
    Both arms start at the IK solution for the centre of their reach planes, at rest; the
    cursor at the centre. The target direction (uniform among ``n_targets``) and the delay
    (uniform in ``delay_s``) are drawn from ``env.np_random``, the only source of randomness:
    the encoder samples spikes with it too, so the same seed gives the same episode.

    ``reset(options={"path": path, "duration_s": s})`` replaces one episode's trial by
    following ``path`` (a callable: times (n,) s -> hand positions (n, 2) m, starting at the
    centre; see ``jenkins_env.envs.task.WaypointPath`` and ``SampledPath``), judged like
    ``JenkinsTrack-v0``, truncated after ``duration_s``. ``jenkins demo`` uses it.

    ## Episode End
    ### Termination
    When the follower has stayed within ``target_window_m`` of the target for ``hold_s``
    after the go cue (leaving the window restarts the hold).
    ### Truncation
    After ``max_episode_s`` (default 4 s, 200 steps).

    ## Arguments
    ```python
    import gymnasium as gym
    import jenkins_env
    env = gym.make("JenkinsReach-v0", encoder="analytic", intention="open_loop")
    ```

    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | ``encoder`` | str | ``"transformer"`` | ``"transformer"``, ``"analytic"`` or a checkpoint folder; a missing shipped transformer falls back to analytic with a warning |
    | ``intention`` | str | ``"feedback"`` | ``"feedback"`` or ``"open_loop"`` (see Description) |
    | ``backend`` | str | ``"sim"`` | ``"sim"`` (MuJoCo) or ``"hardware"`` (Dynamixel; ``follower_port`` etc.) |
    | ``render_mode`` | str | None | ``"rgb_array"``: MuJoCo offscreen (``MUJOCO_GL=egl``) |
    | ``seed`` | int | None | seed of the first reset when ``reset`` gets none |
    | ``obs_window`` | int | None | K: observe the last K bins |
    | ``decay`` | float | 0.95 | the decay filter's lambda (the original code used 0.9) |
    | ``action_limit`` | float | 1.5 | action bound (m/s) |
    | ``max_episode_s`` | float | 4.0 | truncation time (s) |
    | ``n_targets`` | int | 8 | target directions |
    | ``target_distance_m`` | float | 0.08 | centre to target (hand m); the hold against the leak needs ``(1 - decay) * distance / dt`` |
    | ``target_window_m`` | float | 0.02 | acceptance radius (hand m) |
    | ``center_hold_s`` | float | 0.2 | hold before the target appears |
    | ``delay_s`` | (float, float) | (0.2, 0.4) | range of the target-to-go-cue delay |
    | ``hold_s`` | float | 0.3 | hold on the target needed for success |
    | ``reaction_time_s`` | float | 0.2 | go cue to movement onset |
    | ``movement_s`` | float | 0.5 | duration of the minimum-jerk reach |
    | ``feedback_tau_s`` | float | 0.2 | time constant of the feedback correction |
    | ``distance_weight``, ``success_reward``, ``effort_weight`` | float | 10, 10, 0.01 | reward weights |
    | ``follower_port``, ``leader_port`` | str | None | serial ports (hardware backend) |
    | ``follower_calibration``, ``leader_calibration`` | str | None | calibration JSON files (hardware; default: where ``jenkins calibrate`` writes them) |
    | ``latency_ms`` | float | 16 | the USB adapter's latency timer (hardware) |

    ``backend="hardware"`` drives the real follower (``jenkins_env.hw.arm.DynamixelArm``) and
    waits for its 20 ms tick each step. A real leader is moved by a person (torque off), so
    the leader pose in ``info`` is the plan's (IK and FK, nothing moves) unless
    ``leader_port`` is given, in which case the real leader is read and reported.

    The tracking task's parameters (``track_*``) are described on ``JenkinsTrack-v0``.

    ## Version History
    * v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1.0 / BIN_S))}

    def __init__(self, **kwargs):
        self.config = EnvConfig.from_kwargs(**kwargs)
        self.render_mode = self.config.render_mode
        self.encoder = load_env_encoder(self.config)
        self.loop = ClosedLoop(self.config)
        self.n_units = self.encoder.n_units
        self.observation_space = observation_space(self.n_units, self.config.obs_window)
        self.action_space = action_space(self.config)
        self._window = CountWindow(1, self.n_units, self.config.obs_window)
        self._seed_pending = self.config.seed is not None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None and self._seed_pending:
            seed = self.config.seed
        self._seed_pending = False
        super().reset(seed=seed)
        lookahead, info = self.loop.reset(self.np_random, options)
        self.encoder.reset(1)
        counts = self.encoder.step(lookahead[None], [self.np_random])
        return self._window.reset(counts)[0], info

    def step(self, action):
        lookahead, reward, terminated, truncated, info = self.loop.step(action)
        counts = self.encoder.step(lookahead[None], [self.np_random])
        return self._window.push(counts)[0], reward, terminated, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.loop.render()
        return None

    def close(self):
        self.loop.close()

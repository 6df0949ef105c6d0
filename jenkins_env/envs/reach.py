"""``JenkinsReach-v0``: centre-out reaching through a simulated brain-computer interface."""

from __future__ import annotations

import gymnasium as gym

from jenkins_env.constants import BIN_S
from jenkins_env.envs.config import EnvConfig
from jenkins_env.envs.loop import ClosedLoop
from jenkins_env.envs.spaces import CountWindow, action_space, observation_space


class JenkinsReachEnv(gym.Env):
    r"""
    ## Description
    A brain-computer-interface loop after *Project Jenkins* (Zahorodnii & Yanovsky, 2025). A
    simulated monkey, Jenkins, performs a centre-out reaching task: hold at the centre, a
    target appears in one of ``n_targets`` directions, a delay, the go cue, then reach and hold
    on the target. The simulated user's hand is the *leader* Koch v1.1 arm (MuJoCo); an
    encoder (the paper's transformer, or a fast analytic model) turns the hand's planned
    velocity into synthetic motor-cortex spike counts of 192 units in 20 ms bins: the
    observation. The agent is the decoder: its action is a decoded hand velocity, filtered
    into a cursor (:mod:`jenkins_env.filters`), mapped onto the robot's reach plane, turned
    into joint targets by mink IK and sent to the *follower* arm, which MuJoCo steps for
    20 ms. The task is solved when the follower's end effector holds on the target.

    One step is one 20 ms bin: ``action -> CursorFilter -> hand_to_robot ->
    ReachPlane.to_world -> IKSolver -> follower.send_targets -> tick -> task, reward ->
    the user plans the next bin (the leader moves by it) -> encoder -> observation``.

    **The cursor filter.** ``v_s = alpha v_s + (1 - alpha) gain v`` with
    ``alpha = exp(-dt / smoothing_s)``, then ``p = decay p + v_s dt``, the cursor bounded to
    the follower's reach plane (``+-0.16`` m of hand space per axis). The default is the BCI
    setting: exact integration (``decay=1``) of a lightly smoothed velocity
    (``smoothing_s=0.1``; BMI3D's Kalman state model smooths more, 0.8 per 100 ms, and
    Willett et al. 2019 found the best smoothing grows with decoding noise). The paper's
    filter is ``decay=0.95, smoothing_s=0``: the cursor leaks toward the centre with a time
    constant of 0.4 s, which forgets drift but needs a steady outward command
    ``(1 - decay) * distance / dt`` to hold away from the centre (0.2 m/s at 8 cm).

    **The simulated user** (:mod:`jenkins_env.envs.intention`). Its reference is a
    minimum-jerk reach from the centre to the target, starting one ``reaction_time_s`` after
    the go cue and lasting ``movement_s``. With ``intention="feedback"`` (default) the user
    sees the follower's end effector ``visual_delay_s`` late (200 ms, as the simulated user
    of Willett et al. 2019), predicts where it is now with an internal forward model of the
    cursor filter driven by its own commands since then, and re-plans every bin: the
    reference plus a minimum-jerk correction of the predicted error that starts from its
    current velocity and acceleration and vanishes over the time left in the movement (at
    least ``correction_s``). On the target (within half the window while the reference
    rests) it intends no correction. With ``intention="open_loop"`` the hand replays the
    reference exactly, whatever the follower does. The hand (the leader arm) moves by exactly
    the intended velocity: ``info["intended_velocity"]`` is the oracle's action, the encoder
    sees it with the 39 planned velocities after it (its 40-bin look-ahead, as the paper
    differentiated the leader's positions), and the leader's forward-kinematics velocity
    ``info["leader_velocity"]`` after the step matches it. Under a leaky filter the feedback
    user adds the outward command that holds the cursor against the leak, so its hand drifts
    outward while the cursor holds. Intended velocities are clipped to the action bounds.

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
    | ``cursor`` (2,) m | the cursor filter's position (hand space) |
    | ``seen_follower`` (2,) m | the follower as the user sees it, ``visual_delay_s`` late |
    | ``predicted_cursor`` (2,) m | where the user's forward model puts the follower now |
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
    | ``encoder`` | str | ``"transformer"`` | ``"transformer"``, ``"analytic"``, ``"generator"`` (the embedded session's own spiking model, the ground truth the others learn) or a checkpoint folder; a missing shipped transformer falls back to analytic with a warning |
    | ``intention`` | str | ``"feedback"`` | ``"feedback"`` or ``"open_loop"`` (see Description) |
    | ``backend`` | str | ``"sim"`` | ``"sim"`` (MuJoCo) or ``"hardware"`` (Dynamixel; ``follower_port`` etc.) |
    | ``render_mode`` | str | None | ``"rgb_array"``: MuJoCo offscreen (``MUJOCO_GL=egl``) |
    | ``seed`` | int | None | seed of the first reset when ``reset`` gets none |
    | ``obs_window`` | int | None | K: observe the last K bins |
    | ``decay`` | float | 1.0 | the cursor filter's position decay (1 = exact integration; the paper's: 0.95) |
    | ``smoothing_s`` | float | 0.1 | the cursor filter's velocity smoothing time constant (s; 0 = none) |
    | ``gain`` | float | 1.0 | the cursor filter's output gain on the decoded velocity |
    | ``action_limit`` | float | 1.5 | action bound (m/s) |
    | ``max_episode_s`` | float | 4.0 | truncation time (s) |
    | ``n_targets`` | int | 8 | target directions |
    | ``target_distance_m`` | float | 0.08 | centre to target (hand m) |
    | ``target_window_m`` | float | 0.02 | acceptance radius (hand m) |
    | ``center_hold_s`` | float | 0.2 | hold before the target appears |
    | ``delay_s`` | (float, float) | (0.2, 0.4) | range of the target-to-go-cue delay |
    | ``hold_s`` | float | 0.3 | hold on the target needed for success |
    | ``reaction_time_s`` | float | 0.2 | go cue to movement onset |
    | ``movement_s`` | float | 0.5 | duration of the minimum-jerk reach |
    | ``visual_delay_s`` | float | 0.2 | how late the user sees the follower (s) |
    | ``correction_s`` | float | 0.3 | shortest time over which the user plans a correction (s) |
    | ``distance_weight``, ``success_reward``, ``effort_weight`` | float | 10, 10, 0.01 | reward weights |
    | ``follower_port``, ``leader_port`` | str | None | serial ports (hardware backend) |
    | ``follower_calibration``, ``leader_calibration`` | str | None | calibration JSON files (hardware; default: where ``jenkins calibrate`` writes them) |
    | ``latency_ms`` | float | 16 | the USB adapter's latency timer (hardware) |

    ``backend="hardware"`` drives the real follower (``jenkins_env.hw.follower.DynamixelArm``) and
    waits for its 20 ms tick each step. A real leader is moved by a person (torque off), so
    the leader pose in ``info`` is the plan's (IK and FK, nothing moves) unless
    ``leader_port`` is given, in which case the real leader is read and reported.

    The tracking task's parameters (``track_*``) are described on ``JenkinsTrack-v0``.

    ## Version History
    * v0 (0.2.0, third change): the embedded session is generator v4 (units tuned more
      strongly to velocity, so it decodes like real Jenkins: ridge R² 0.74 on held-out
      centre-out trials against a Wiener filter's 0.75 on real maze reaches; v3 gave 0.71)
      and every shipped model is retrained on it, the transformer encoder included, so the
      same seed gives other spikes. Scored by the ``*-v4`` suites (``*-v3`` are retired).
    * v0 (0.2.0, second change): the simulated user's plan, look-ahead included, stays inside
      its hand's workspace; before, a hand held at the edge still planned (and the encoder
      encoded) a push it could not make, which decoders turned into movement. Scored by the
      ``*-v3`` suites (the ``*-v2`` ones are retired).
    * v0 (0.2.0): a closed loop that closes. The cursor filter integrates exactly by default
      (``decay=1``, was 0.95) and smooths velocity (``smoothing_s=0.1``; new ``gain``); the
      leader arm is the user's hand and the encoder's input is its planned velocity (no
      longer the command that inverts the leaky filter); the feedback user sees the follower
      200 ms late and predicts (``visual_delay_s``, ``correction_s`` replace
      ``feedback_tau_s``); the shipped transformer encoder is retrained on generator v3
      (weights sha256 51810bf5...), so the same seed gives other spikes. Scores of 0.1.0
      are not comparable: the ``*-v0`` suites (and the interim ``*-v1``, scored with the
      first v3 encoder) are retired for ``*-v2``. ``decay=0.95, smoothing_s=0`` gives the
      paper's filter.
    * v0 (0.1.0): initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1.0 / BIN_S))}

    def __init__(self, **kwargs):
        self.config = EnvConfig.from_kwargs(**kwargs)
        self.render_mode = self.config.render_mode
        from jenkins_env.encoders import load_encoder

        self.encoder = load_encoder(self.config.encoder)
        self.loop = ClosedLoop(self.config)
        self.n_units = self.encoder.n_units
        self.observation_space = observation_space(self.n_units, self.config.obs_window)
        self.action_space = action_space(self.config.action_limit)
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

"""Turn whatever a user calls a decoder into one thing the runner can drive, episode by episode.

Accepted (see :func:`resolve_decoder`):

- a streaming decoder: ``reset()`` and ``step(spike_counts (n_units,)) -> velocity (2,)`` m/s
  (every :mod:`jenkins_env.decoders` decoder); each episode gets its own deep copy;
- a policy of :mod:`jenkins_env.policies` (``reset()``, ``act(observation, info)``);
- a stable-baselines3 model or policy (``predict(observations, deterministic=True)``), called
  once per step for all parallel episodes;
- a class or zero-argument factory returning one of the above, made anew for every episode;
- a name: ``oracle``, ``random``, ``mlp``, ``ridge``, ``kalman``, ``gru``, ``ppo``; a checkpoint
  folder (``card.json``); a stable-baselines3 ``.zip``; or ``"module:attr"``.

A decoder that raises, returns NaN or infinity, or returns something that is not two numbers
fails only the episode it was driving: :meth:`Controller.act` returns the error for it.
"""

from __future__ import annotations

import copy
import importlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from jenkins_env.checkpoint import CARD_FILE
from jenkins_env.constants import SHIPPED_DECODERS
from jenkins_env.errors import JenkinsError, unknown_name

BUILTIN_DECODERS = ("oracle", "random", *SHIPPED_DECODERS, "ppo")


class DecoderFailure(JenkinsError):
    """A decoder's output at one step is unusable (not two finite numbers) or it raised."""


def check_velocity(value) -> np.ndarray:
    """``value`` as a finite float64 (2,) velocity, or :class:`DecoderFailure` saying why."""
    from jenkins_env.envs.loop import as_hand_velocity

    try:
        return as_hand_velocity(value)
    except ValueError as exc:
        raise DecoderFailure(f"decoder output {exc}") from None


def describe_error(error: BaseException) -> str:
    if isinstance(error, DecoderFailure):
        return str(error)
    return f"decoder raised {type(error).__name__}: {error}"


class Controller:
    """Acts for up to ``n`` parallel episodes ("slots"); subclasses decide how."""

    name: str

    def start(self, slot: int, seed: int) -> None:
        """A new episode, reset with ``seed``, begins in ``slot``."""

    def act(self, slots: list[int], observations, infos: list[dict]) -> list:
        """One (2,) action or one exception per slot in ``slots``."""
        raise NotImplementedError


class PolicyController(Controller):
    """One policy per episode, made by ``make_policy(seed)``, acting on its own observation."""

    def __init__(self, name: str, make_policy: Callable[[int], object]):
        self.name = name
        self.make_policy = make_policy
        self.policies: dict[int, object] = {}

    def start(self, slot: int, seed: int) -> None:
        policy = self.make_policy(seed)
        policy.reset()
        self.policies[slot] = policy

    def act(self, slots, observations, infos):
        out = []
        for slot, observation, info in zip(slots, observations, infos, strict=True):
            try:
                out.append(check_velocity(self.policies[slot].act(observation, info)))
            except Exception as error:  # any failure of user code fails this episode only
                out.append(error)
        return out


class BatchController(Controller):
    """A stable-baselines3 model or policy: one ``predict`` for all active slots.

    A model trained on windows of K bins (observation space (K, n_units), e.g. with the env's
    ``obs_window=K``) run on an env that gives the newest bin gets each episode's last K bins,
    oldest first, zeros before the episode began, as the env's own window would give it.
    """

    def __init__(self, name: str, model):
        self.name = name
        self.model = model
        space = getattr(model, "observation_space", None)
        shape = getattr(space, "shape", None)
        self.window_bins = shape[0] if shape is not None and len(shape) == 2 else None
        self.windows: dict[int, np.ndarray] = {}

    def start(self, slot: int, seed: int) -> None:
        self.windows.pop(slot, None)

    def _windowed(self, slots, observations) -> np.ndarray:
        observations = np.asarray(observations, dtype=np.float32)
        if self.window_bins is None or observations.ndim != 2:
            return observations
        out = []
        for slot, newest in zip(slots, observations, strict=True):
            window = self.windows.get(slot)
            if window is None:
                window = np.zeros((self.window_bins, newest.shape[-1]), dtype=np.float32)
            window = np.concatenate([window[1:], newest[None]])
            self.windows[slot] = window
            out.append(window)
        return np.stack(out)

    def act(self, slots, observations, infos):
        try:
            actions, _ = self.model.predict(self._windowed(slots, observations), deterministic=True)
            actions = np.asarray(actions, dtype=np.float64)
            if actions.shape != (len(slots), 2):
                raise DecoderFailure(
                    f"predict returned shape {actions.shape} for {len(slots)} observations; "
                    f"expected ({len(slots)}, 2)"
                )
        except Exception as error:  # the whole batch shares one call, so it shares the failure
            return [error] * len(slots)
        out = []
        for action in actions:
            try:
                out.append(check_velocity(action))
            except DecoderFailure as error:
                out.append(error)
        return out


def _decoder_policy(prototype, fresh: bool):
    from jenkins_env.policies import DecoderPolicy

    def make(seed: int):
        decoder = prototype() if fresh else copy.deepcopy(prototype)
        return DecoderPolicy(decoder)

    return make


def _is_streaming_decoder(obj) -> bool:
    return callable(getattr(obj, "reset", None)) and callable(getattr(obj, "step", None))


def _is_policy(obj) -> bool:
    return callable(getattr(obj, "reset", None)) and callable(getattr(obj, "act", None))


def _is_sb3(obj) -> bool:
    return callable(getattr(obj, "predict", None)) and not _is_streaming_decoder(obj)


def _from_object(obj, name: str, action_limit: float) -> Controller:
    if isinstance(obj, type) or not (_is_streaming_decoder(obj) or _is_policy(obj) or _is_sb3(obj)):
        return _from_factory(obj, name, action_limit)
    if _is_streaming_decoder(obj):
        return PolicyController(name, _decoder_policy(obj, fresh=False))
    if _is_policy(obj):
        return PolicyController(name, lambda seed: copy.deepcopy(obj))
    return BatchController(name, obj)


def _from_factory(factory, name: str, action_limit: float) -> Controller:
    """A class or zero-argument factory: one new instance per episode (SB3: one for all)."""
    sample = None
    if callable(factory):
        try:
            sample = factory()
        except Exception as exc:  # a user's constructor: any failure means "cannot build it"
            raise JenkinsError(f"calling {name}() to make a decoder failed: {exc}") from exc
    if _is_streaming_decoder(sample):
        return PolicyController(name, _decoder_policy(factory, fresh=True))
    if _is_policy(sample):
        return PolicyController(name, lambda seed: factory())
    if _is_sb3(sample):
        return BatchController(name, sample)
    raise JenkinsError(
        f"{name} is not a decoder: give an object with reset() and step(spike_counts) -> "
        "velocity (2,), a stable-baselines3 model (predict), a policy (reset, act), or a "
        "class making one"
    )


def _import(spec: str):
    module_name, _, attr = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise JenkinsError(f"cannot import {module_name!r} for decoder {spec!r}: {exc}") from exc
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise JenkinsError(f"{module_name!r} has no attribute {attr!r} (decoder {spec!r})")
        obj = getattr(obj, part)
    return obj


def shipped_ppo_path() -> Path:
    """The shipped PPO agent (``models/ppo/model.zip``)."""
    from jenkins_env.resources import model_path

    return model_path("ppo") / "model.zip"


def _load_sb3(path: Path):
    from stable_baselines3 import PPO

    if not path.is_file():
        raise JenkinsError(
            f"no stable-baselines3 model at {path}; train one with `jenkins train ppo`"
        )
    try:
        return PPO.load(str(path), device="cpu")
    except Exception as exc:  # SB3 raises several types for a foreign or damaged zip
        raise JenkinsError(f"{path} is not a stable-baselines3 PPO model ({exc})") from exc


def resolve_decoder(
    decoder, *, n_units: int | None = None, action_limit: float = 1.5
) -> Controller:
    """A :class:`Controller` for ``decoder`` (an object or a name, path or ``module:attr``)."""
    from jenkins_env import policies

    if not isinstance(decoder, (str, Path)):
        return _from_object(decoder, type(decoder).__name__, action_limit)
    spec = str(decoder)
    if spec == "oracle":
        return PolicyController(spec, lambda seed: policies.OraclePolicy())
    if spec == "random":
        return PolicyController(spec, lambda seed: policies.RandomPolicy(action_limit, seed=seed))
    if spec in SHIPPED_DECODERS:
        from jenkins_env.decoders import load_decoder

        return _from_object(load_decoder(spec, n_units=n_units), spec, action_limit)
    if spec == "ppo":
        return BatchController(spec, _load_sb3(shipped_ppo_path()))
    path = Path(spec)
    if path.is_dir() and (path / CARD_FILE).is_file():
        from jenkins_env.decoders import load_decoder

        return _from_object(load_decoder(path, n_units=n_units), spec, action_limit)
    if path.suffix == ".zip":
        return BatchController(spec, _load_sb3(path))
    if ":" in spec and not path.exists():
        return _from_object(_import(spec), spec, action_limit)
    if path.exists():
        raise JenkinsError(
            f"{spec} is neither a decoder checkpoint folder (with {CARD_FILE}) nor a "
            "stable-baselines3 .zip"
        )
    raise unknown_name("decoder", spec, [*BUILTIN_DECODERS, "PATH", "module:attr"])

"""A native vector env: N closed loops, one batched encoder call per step, optionally on several cores.

``gym.make_vec("JenkinsReach-v0", num_envs=N, vectorization_mode="vector_entry_point")``
builds :class:`JenkinsVectorEnv`. Copy ``i`` owns its own generator (seeded ``seed + i``
by ``reset(seed=seed)``, as ``SyncVectorEnv`` does) for its task draws and its spike
sampling, so the vector env is step for step the same as N single envs seeded alike; it
autoresets in gymnasium's default ``NEXT_STEP`` mode (the step after an episode ends
returns the first observation of the next one, with reward 0).

``workers=K`` (or ``"auto"``: one per available core) splits the copies into K contiguous
blocks: this process steps the first, each other block steps in its own worker process
(its loops, its share of the encoder's streams, its generators), at the same time. Every
copy computes exactly what it would alone, so the numbers do not depend on ``workers``.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import sys

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from jenkins_env.constants import BIN_S
from jenkins_env.envs.config import EnvConfig
from jenkins_env.envs.loop import ClosedLoop
from jenkins_env.envs.spaces import CountWindow, action_space, observation_space


class JenkinsVectorEnv(VectorEnv):
    """``num_envs`` copies of a Jenkins env sharing one encoder (the keywords of ``gym.make``).

    ``workers``: how many processes step the copies (1: all in this one; ``"auto"``: one per
    core this process may use, at most one per copy).
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": int(round(1.0 / BIN_S)),
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(self, num_envs: int = 1, workers: int | str = 1, **kwargs):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        self.config = EnvConfig.from_kwargs(**kwargs)
        if self.config.backend == "hardware" and num_envs > 1:
            raise ValueError(
                f"backend='hardware' drives one pair of real arms, so num_envs must be 1 "
                f"(got {num_envs}); use backend='sim' for parallel copies"
            )
        self.num_envs = num_envs
        self.workers = min(_worker_count(workers), num_envs)  # hardware: num_envs is 1
        self.render_mode = self.config.render_mode
        from jenkins_env.encoders import load_encoder

        self.encoder = load_encoder(self.config.encoder)
        self.n_units = self.encoder.n_units
        self.single_observation_space = observation_space(self.n_units, self.config.obs_window)
        self.single_action_space = action_space(self.config.action_limit)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        bounds = np.linspace(0, num_envs, self.workers + 1).round().astype(int)
        self._blocks = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        self._remotes = [_Remote(self.config, self.encoder, block) for block in self._blocks[1:]]
        try:
            for remote in self._remotes:
                remote.receive()  # built, or the error that stopped it
            self._local = _Block(self.config, self.encoder, self._blocks[0])
        except BaseException:
            for remote in self._remotes:
                remote.close()
            raise
        self._started = False
        self._seed_pending = self.config.seed is not None

    @property
    def loops(self) -> list[ClosedLoop]:
        """The closed loops of the copies, when they all run in this process (``workers=1``)."""
        if self._remotes:
            raise AttributeError(
                f"the copies run in {self.workers} processes (workers={self.workers}); "
                "only workers=1 keeps every loop in this one"
            )
        return self._local.loops

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        if seed is None and self._seed_pending:
            seed = self.config.seed
        self._seed_pending = False
        seeds = _seeds(seed, self.num_envs)
        if self._remotes:
            _check_picklable(options)
        results = self._on_blocks("reset", [(seeds[block], options) for block in self._blocks])
        self._started = True
        return _concatenate([r[0] for r in results]), _merge_infos([r[1] for r in results])

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(
                f"actions must have shape (num_envs, 2) = ({self.num_envs}, 2) hand m/s, "
                f"got {actions.shape}"
            )
        results = self._on_blocks("step", [(actions[block],) for block in self._blocks])
        if len(results) == 1:
            return results[0]
        observations, rewards, terminated, truncated, infos = zip(*results, strict=True)
        return (
            _concatenate(observations),
            _concatenate(rewards),
            _concatenate(terminated),
            _concatenate(truncated),
            _merge_infos(infos),
        )

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        blocks = self._on_blocks("render", [()] * len(self._blocks))
        return tuple(frame for frames in blocks for frame in frames)

    def _on_blocks(self, command: str, arguments: list[tuple]) -> list:
        """``_Block.<command>(*arguments[i])`` on every block ``i`` at once, results in order.

        Every worker's answer is collected even when another block failed, so the pipes stay
        in step; then the first failure is raised.
        """
        for remote, argument in zip(self._remotes, arguments[1:], strict=True):
            remote.send(command, argument)
        results, failure = [], None
        try:
            results.append(getattr(self._local, command)(*arguments[0]))
        except Exception as exc:  # noqa: BLE001 - raised once the workers have answered
            failure = exc
        for remote in self._remotes:
            try:
                results.append(remote.receive())
            except Exception as exc:  # noqa: BLE001 - the first failure is raised
                failure = failure or exc
        if failure is not None:
            raise failure
        return results

    def close_extras(self, **kwargs):
        try:
            for remote in self._remotes:
                remote.close()
        finally:
            self._local.close()


class _Block:
    """Copies ``block`` of a vector env in one process: their loops, streams and generators."""

    def __init__(self, config: EnvConfig, encoder, block: slice):
        self.config, self.encoder, self.offset = config, encoder, block.start
        self.n = block.stop - block.start
        self.loops = [ClosedLoop(config) for _ in range(self.n)]
        self.window = CountWindow(self.n, encoder.n_units, config.obs_window)
        self.rngs: list[np.random.Generator] = []
        self.needs_reset = np.zeros(self.n, dtype=bool)

    def reset(self, seeds: list[int | None], options: dict | None):
        self.rngs = [seeding.np_random(s)[0] for s in seeds]
        lookaheads, infos = [], []
        for loop, rng in zip(self.loops, self.rngs, strict=True):
            lookahead, info = loop.reset(rng, options)
            lookaheads.append(lookahead)
            infos.append(info)
        self.encoder.reset(self.n)
        counts = self.encoder.step(np.stack(lookaheads), self.rngs)
        self.needs_reset[:] = False
        return self.window.reset(counts), batch_infos(infos)

    def step(self, actions: np.ndarray):
        rewards = np.zeros(self.n)
        terminated = np.zeros(self.n, dtype=bool)
        truncated = np.zeros(self.n, dtype=bool)
        lookaheads, infos = [], []
        restarted = np.flatnonzero(self.needs_reset)
        for i, loop in enumerate(self.loops):
            if self.needs_reset[i]:
                lookahead, info = loop.reset(self.rngs[i])
            else:
                try:
                    lookahead, rewards[i], terminated[i], truncated[i], info = loop.step(actions[i])
                except ValueError as exc:
                    raise ValueError(f"env {self.offset + i}: {exc}") from exc
            lookaheads.append(lookahead)
            infos.append(info)
        self.encoder.reset_streams(restarted)
        counts = self.encoder.step(np.stack(lookaheads), self.rngs)
        self.window.buffer[restarted] = 0.0
        observations = self.window.push(counts)
        self.needs_reset = terminated | truncated
        return observations, rewards, terminated, truncated, batch_infos(infos)

    def render(self) -> tuple:
        return tuple(loop.render() for loop in self.loops)

    def close(self) -> None:
        for loop in self.loops:
            loop.close()


class _Remote:
    """A :class:`_Block` in a worker process, driven over a pipe (see :func:`_serve`)."""

    def __init__(self, config: EnvConfig, encoder, block: slice):
        self.block = block
        context = multiprocessing.get_context("fork" if sys.platform == "linux" else "spawn")
        self.conn, child = context.Pipe()
        self.process = context.Process(
            target=_serve,
            args=(child, config, encoder, block),
            name=f"jenkins-vector-{block.start}-{block.stop}",
            daemon=True,
        )
        self.process.start()
        child.close()
        self.pending = True  # until the block is built

    def send(self, command: str, argument) -> None:
        self.conn.send((command, argument))
        self.pending = True

    def receive(self):
        try:
            status, value = self.conn.recv()
        except EOFError:
            raise RuntimeError(
                f"the worker process of envs {self.block.start}..{self.block.stop - 1} ended "
                f"(exit code {self.process.exitcode})"
            ) from None
        finally:
            self.pending = False
        if status == "error":
            raise value
        return value

    def close(self, timeout_s: float = 10.0) -> None:
        if self.process.is_alive():
            try:
                if self.pending:
                    self.receive()
                self.send("close", None)
                self.receive()
            except (OSError, RuntimeError, ValueError):
                pass
            self.process.join(timeout_s)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def _serve(conn, config: EnvConfig, encoder, block: slice) -> None:
    """A worker's loop: build the block, then answer commands until ``close``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the main process's to handle
    if "torch" in sys.modules:  # one thread: the work is split by processes already
        sys.modules["torch"].set_num_threads(1)
    try:
        local = _Block(config, encoder, block)
    except Exception as exc:  # noqa: BLE001 - reported to the main process
        conn.send(("error", exc))
        return
    conn.send(("ok", None))
    while True:
        try:
            command, argument = conn.recv()
        except (EOFError, OSError):
            return
        if command == "close":
            local.close()
            conn.send(("ok", None))
            return
        try:
            conn.send(("ok", getattr(local, command)(*argument)))
        except Exception as exc:  # noqa: BLE001 - reported to the main process
            conn.send(("error", exc))


def _check_picklable(options) -> None:
    try:
        pickle.dumps(options)
    except Exception as exc:  # noqa: BLE001 - pickle raises several kinds
        raise ValueError(
            f"with workers > 1 the reset options go to worker processes, so they must pickle "
            f"(a path given as a module-level function or object, not a lambda): {exc}"
        ) from None


def _worker_count(workers: int | str) -> int:
    if workers == "auto":
        if hasattr(os, "sched_getaffinity"):
            return max(1, len(os.sched_getaffinity(0)))
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be a positive int or 'auto', got {workers!r}")
    return int(workers)


def batch_infos(infos: list[dict]) -> dict:
    """The copies' info dicts batched exactly as ``VectorEnv._add_info`` batches them.

    Each key holds an array over the copies (its dtype that of the first copy's value) and
    then its ``_key`` mask; nested dicts are batched alike. When every copy has the same keys
    and value types (the env's infos always do) each key is built in one go, else copy by
    copy as gymnasium does.
    """
    n, first, out = len(infos), infos[0], {}
    mask = np.ones(n, dtype=np.bool_)
    keys = first.keys()
    if any(info.keys() != keys for info in infos):
        return _add_infos(infos)
    for key, value in first.items():
        kind = type(value)
        values = [info[key] for info in infos]
        if n > 1 and any(type(v) is not kind for v in values):
            return _add_infos(infos)
        if kind is np.ndarray:
            shape, dtype = value.shape, value.dtype
            if n > 1 and any(v.shape != shape or v.dtype != dtype for v in values):
                return _add_infos(infos)
            array = value[None].copy() if n == 1 else np.array(values)
        elif kind is dict:
            array = batch_infos(values)
        elif kind in (int, float, bool) or issubclass(kind, np.number):
            array = np.array(values, dtype=kind)
        else:
            array = np.empty(n, dtype=object)
            array[:] = values
        out[key] = array
        out[f"_{key}"] = mask.copy()
    return out


def _add_infos(infos: list[dict]) -> dict:
    """``VectorEnv._add_info`` of each copy's info in turn (gymnasium's own batching)."""
    batcher, out = VectorEnv(), {}
    batcher.num_envs = len(infos)
    for i, info in enumerate(infos):
        out = batcher._add_info(out, info, i)
    return out


def _concatenate(arrays):
    return arrays[0] if len(arrays) == 1 else np.concatenate(arrays)


def _merge_infos(infos: list[dict]) -> dict:
    """Batched infos of consecutive blocks of copies as one batch."""
    if len(infos) == 1:
        return infos[0]
    return {
        key: _merge_infos([i[key] for i in infos])
        if isinstance(value, dict)
        else np.concatenate([i[key] for i in infos])
        for key, value in infos[0].items()
    }


def _seeds(seed, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"reset got {len(seeds)} seeds for {n} envs; pass one int or {n} seeds")
    return seeds

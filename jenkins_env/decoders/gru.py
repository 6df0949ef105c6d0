"""A recurrent decoder: a GRU reads one bin of counts per step and carries the movement in its state.

Per member: standardised counts -> dropout (training only) -> linear -> ReLU -> GRU cell ->
linear -> velocity (standardised); the decoder averages ``members`` such networks trained
from different seeds. Where the MLP sees a fixed 300 ms window, the GRU's state integrates
evidence for as long as it helps, which is what slow, continuous movement needs: its
per-bin signal is weak against the spiking noise, and a window short enough to keep reaches
crisp shrinks slow movement toward zero (the MLP's gain on the demo's 0.13 m/s circle is
0.57). Its cost: after reaches unlike the session's (short and slow), its state lets the
hold drift more than the MLP's does (measured in the README).

Training (torch): whole episodes (trials) as sequences, mini-batches of ``batch_size``
episodes padded and masked, MSE, AdamW with a one-cycle learning rate, gradients clipped
to norm 1. Inference is numpy with the normalisation folded into the first and last layers;
``predict`` steps every episode of a batch in parallel through the same cell ``step`` uses,
from a zero state at each episode start (the window rule's counterpart: nothing crosses an
episode's edge). A fitted GRU refits (``decoder.fit(episodes)``, ReFIT) its readout only: every
member's output layer on the members' states, by least squares, as the MLP does.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, fields, replace

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from jenkins_env.constants import BIN_S
from jenkins_env.decoders.base import (
    CardDecoder,
    readout_refit_card,
    refit_readout,
    stack_episodes,
    standardisation,
    training_device,
)
from jenkins_env.decoders.windows import check_counts, trial_bounds
from jenkins_env.errors import CheckpointError
from jenkins_env.evaluation.metrics import r2_score

STATE_RULE = "a zero state at each episode's (trial's) first bin; every bin is predicted"
"""How episodes start, in words, as the model card records it."""


@dataclass(frozen=True)
class GRUConfig:
    """Training settings; the defaults are the shipped recipe.

    ``hidden``: the GRU's state size (and its input layer's). ``input_dropout``: probability
    of zeroing a unit's count while training. ``weight_decay``: AdamW's decoupled penalty.
    ``batch_size``: episodes per step. ``members``: networks trained with seeds ``seed``,
    ``seed + 1``, ... whose outputs are averaged.
    """

    hidden: int = 128
    epochs: int = 30
    lr: float = 2e-3
    batch_size: int = 16
    input_dropout: float = 0.4
    weight_decay: float = 1e-2
    members: int = 3
    seed: int = 0
    device: str = "cpu"

    def __post_init__(self):
        if self.hidden < 1 or self.epochs < 1 or self.batch_size < 1 or self.members < 1:
            raise ValueError("hidden, epochs, batch_size and members must be >= 1")
        if not self.lr > 0 or self.weight_decay < 0 or not 0 <= self.input_dropout < 1:
            raise ValueError(
                f"lr must be > 0, weight_decay >= 0 and input_dropout in [0, 1); got {self.lr}, "
                f"{self.weight_decay}, {self.input_dropout}"
            )
        if self.device not in ("cpu", "cuda") and not self.device.startswith("cuda:"):
            raise ValueError(f"device must be 'cpu' or 'cuda[:N]', got {self.device!r}")

    def fit(self, episodes, validation=None, progress: bool = False) -> GRUDecoder:
        """A GRU trained on ``episodes``; ``validation`` episodes are scored after every epoch."""
        train = stack_episodes(episodes)
        val = None if validation is None else stack_episodes(validation, "validation").arrays()
        return fit_gru(*train.arrays(), self, val, progress)


class _Network(nn.Module):
    """One member, on standardised counts ``(B, T, U)`` -> standardised velocity ``(B, T, 2)``."""

    def __init__(self, n_units: int, hidden: int, input_dropout: float = 0.0):
        super().__init__()
        self.dropout = nn.Dropout(input_dropout)
        self.input = nn.Linear(n_units, hidden)
        self.gru = nn.GRU(hidden, hidden, batch_first=True)
        self.output = nn.Linear(hidden, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        states, _ = self.gru(torch.relu(self.input(self.dropout(x))))
        return self.output(states)


_PARAMETERS = (
    "input.weight",
    "input.bias",
    "gru.weight_ih_l0",
    "gru.weight_hh_l0",
    "gru.bias_ih_l0",
    "gru.bias_hh_l0",
    "output.weight",
    "output.bias",
)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


class GRUDecoder(CardDecoder):
    """The recurrent decoder; ``predict`` and ``step`` share one float32 cell (:meth:`_cell`)."""

    kind = "gru"

    def __init__(self, card: dict, weights: dict[str, torch.Tensor]):
        super().__init__(card)
        self._state_dict = {name: t.detach().float() for name, t in weights.items()}
        m, u, h = int(card["members"]), self.n_units, int(card["hidden"])
        expected = {
            "input.weight": (m, h, u),
            "input.bias": (m, h),
            "gru.weight_ih_l0": (m, 3 * h, h),
            "gru.weight_hh_l0": (m, 3 * h, h),
            "gru.bias_ih_l0": (m, 3 * h),
            "gru.bias_hh_l0": (m, 3 * h),
            "output.weight": (m, 2, h),
            "output.bias": (m, 2),
        }
        shapes = {name: tuple(t.shape) for name, t in self._state_dict.items()}
        if shapes != expected:
            raise CheckpointError(
                f"GRU weights {shapes} do not match the card (n_units={u}, hidden={h}, "
                f"members={m}); the checkpoint is damaged: re-train it"
            )
        p = {name: t.double().numpy() for name, t in self._state_dict.items()}
        norm = card["normalisation"]
        count_mean = np.asarray(norm["count_mean"], dtype=float)
        count_std = np.asarray(norm["count_std"], dtype=float)
        vel_mean = np.asarray(norm["velocity_mean"], dtype=float)
        vel_std = np.asarray(norm["velocity_std"], dtype=float)
        # The members side by side: raw counts (U,) -> every member's input layer (m * h,).
        first = (p["input.weight"] / count_std).transpose(2, 0, 1).reshape(u, m * h)
        self._w_in = first.astype(np.float32)
        self._b_in = (p["input.bias"].reshape(-1) - count_mean @ first).astype(np.float32)
        self._w_ih = p["gru.weight_ih_l0"].transpose(0, 2, 1).astype(np.float32)  # (m, h, 3h)
        self._w_hh = p["gru.weight_hh_l0"].transpose(0, 2, 1).astype(np.float32)
        self._b_ih = p["gru.bias_ih_l0"][:, None, :].astype(np.float32)  # (m, 1, 3h)
        self._b_hh = p["gru.bias_hh_l0"][:, None, :].astype(np.float32)
        # Output: the members' mean, back in m/s.
        self._w_out = (p["output.weight"].transpose(0, 2, 1) * vel_std / m).astype(np.float32)
        self._b_out = (p["output.bias"].mean(axis=0) * vel_std + vel_mean).astype(np.float32)
        self._members, self._hidden = m, h
        self.reset()

    def weights(self) -> dict[str, torch.Tensor]:
        return dict(self._state_dict)

    def config(self) -> GRUConfig:
        training = self.card.get("training", {})
        return GRUConfig(
            **{f.name: training[f.name] for f in fields(GRUConfig) if f.name in training}
        )

    def _cell(self, counts: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Counts ``(B, U)`` and states ``(m, B, h)`` -> velocity ``(B, 2)`` m/s, next states."""
        h = self._hidden
        x = np.maximum(counts.astype(np.float32) @ self._w_in + self._b_in, 0)
        x = x.reshape(len(counts), self._members, h).transpose(1, 0, 2)  # (m, B, h)
        gi = x @ self._w_ih + self._b_ih
        gh = state @ self._w_hh + self._b_hh
        gates = _sigmoid(gi[..., : 2 * h] + gh[..., : 2 * h])  # reset, then update
        candidate = np.tanh(gi[..., 2 * h :] + gates[..., :h] * gh[..., 2 * h :])
        update = gates[..., h:]
        state = (1 - update) * candidate + update * state
        velocity = np.einsum("mbh,mhk->bk", state, self._w_out) + self._b_out
        return velocity.astype(float), state

    def _zero_state(self, n: int) -> np.ndarray:
        return np.zeros((self._members, n, self._hidden), dtype=np.float32)

    def reset(self) -> None:
        self._state = self._zero_state(1)

    def step(self, counts) -> np.ndarray:
        velocity, self._state = self._cell(self._one_bin(counts)[None], self._state)
        return velocity[0]

    def predict(self, counts, trial_starts=None) -> np.ndarray:
        return self._run(*self._batch(counts, trial_starts))[0]

    def _run(self, counts, bounds, keep_states: bool = False):
        """Every episode of ``bounds`` in parallel from a zero state: velocity ``(T, 2)`` m/s
        and, with ``keep_states``, every member's state after each bin ``(T, m * h)``."""
        starts, lengths = bounds[:-1], np.diff(bounds)
        out = np.zeros((len(counts), 2))
        states = (
            np.zeros((len(counts), self._members * self._hidden), np.float32)
            if keep_states
            else None
        )
        state = self._zero_state(len(starts))
        for t in range(int(lengths.max(initial=0))):
            live = np.flatnonzero(lengths > t)  # the episodes still running at bin t
            velocity, state[:, live] = self._cell(counts[starts[live] + t], state[:, live])
            out[starts[live] + t] = velocity
            if keep_states:
                states[starts[live] + t] = state[:, live].transpose(1, 0, 2).reshape(len(live), -1)
        return out, states

    def _refit(self, stacked, validation, progress: bool) -> GRUDecoder:
        """This GRU with its readout (every member's output layer, on the members' states) refit
        on ``stacked`` by :func:`base.refit_readout`; this one is unchanged. The states and the
        least-squares fit take seconds, where training anew takes over 15 CPU-minutes."""
        counts, velocity, starts = stacked.arrays()
        _, states = self._run(*self._batch(counts, starts), keep_states=True)
        readout, bias = refit_readout(states, velocity)  # (m * h, 2) on the members' mean
        norm = self.card["normalisation"]
        std, mean = np.asarray(norm["velocity_std"]), np.asarray(norm["velocity_mean"])
        m, h = self._members, self._hidden
        # The decoder averages its members, so each member's block is scaled by m.
        weight = (readout.reshape(m, h, 2) * m / std).transpose(0, 2, 1)
        weights = dict(self._state_dict)
        weights["output.weight"] = torch.from_numpy(weight.astype(np.float32))
        weights["output.bias"] = torch.from_numpy(
            np.tile((bias - mean) / std, (m, 1)).astype(np.float32)
        )
        return GRUDecoder(readout_refit_card(self.card, len(velocity), len(starts) - 1), weights)

    def torch_module(self) -> nn.Module:
        """The stored members with their normalisation: raw counts ``(B, T, U)`` -> ``(B, T, 2)`` m/s."""
        return _RawCountsGRU(self.card, self._state_dict)


class _RawCountsGRU(nn.Module):
    def __init__(self, card: dict, state: dict[str, torch.Tensor]):
        super().__init__()
        self.members = nn.ModuleList(
            _Network(card["n_units"], card["hidden"]) for _ in range(card["members"])
        )
        for i, member in enumerate(self.members):
            member.load_state_dict({name: t[i] for name, t in state.items()})
        norm = card["normalisation"]
        for name in ("count_mean", "count_std", "velocity_mean", "velocity_std"):
            self.register_buffer(name, torch.tensor(norm[name], dtype=torch.float32))

    def forward(self, counts: torch.Tensor) -> torch.Tensor:
        x = (counts - self.count_mean) / self.count_std
        mean = torch.stack([member(x) for member in self.members]).mean(dim=0)
        return mean * self.velocity_std + self.velocity_mean


def _padded(counts, velocity, bounds, norm, device):
    """Episodes as standardised, zero-padded sequences ``(E, L, U)``, targets ``(E, L, 2)``
    and a mask ``(E, L)`` of the real bins."""
    lengths = np.diff(bounds)
    n, longest = len(lengths), int(lengths.max())
    x = np.zeros((n, longest, counts.shape[1]), dtype=np.float32)
    y = np.zeros((n, longest, 2), dtype=np.float32)
    mask = np.zeros((n, longest), dtype=np.float32)
    standard = (counts - norm["count_mean"]) / np.asarray(norm["count_std"])
    target = (velocity - norm["velocity_mean"]) / np.asarray(norm["velocity_std"])
    for e, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        x[e, : hi - lo], y[e, : hi - lo], mask[e, : hi - lo] = standard[lo:hi], target[lo:hi], 1
    return tuple(torch.from_numpy(a).to(device) for a in (x, y, mask))


def fit_gru(
    counts: np.ndarray,
    velocity: np.ndarray,
    trial_starts,
    config: GRUConfig = GRUConfig(),
    validation: tuple | None = None,
    progress: bool = False,
) -> GRUDecoder:
    """Train the GRU on ``counts (T, U)`` -> ``velocity (T, 2)`` m/s, episodes at ``trial_starts``.

    ``validation`` is ``(counts, velocity, trial_starts)`` scored after every epoch (the card
    keeps the members' mean per epoch). Deterministic for a given ``config.seed`` on the CPU.
    """
    counts = check_counts(counts, np.asarray(counts).shape[-1], ndim=2)
    velocity = np.asarray(velocity, dtype=float)
    bounds = trial_bounds(trial_starts, len(counts))
    bounds = bounds[np.concatenate([[True], np.diff(bounds) > 0])]  # drop empty episodes
    device = training_device(config.device)
    norm = standardisation(counts, velocity)
    data = _padded(counts, velocity, bounds, norm, device)
    members, histories = [], []
    started = time.perf_counter()
    for i in range(config.members):
        member = replace(config, seed=config.seed + i)
        label = "gru" if config.members == 1 else f"gru {i + 1}/{config.members}"
        net, history = _train(data, counts.shape[1], member, validation, norm, label, progress)
        members.append({name: t.detach().cpu() for name, t in net.state_dict().items()})
        histories.append(history)
    card = {
        "kind": "decoder/gru",
        "n_units": int(counts.shape[1]),
        "bin_s": BIN_S,
        "hidden": config.hidden,
        "members": config.members,
        "state_rule": STATE_RULE,
        "normalisation": norm,
        "training": {
            **asdict(config),
            "loss": "mse",
            "optimiser": "adamw, one-cycle learning rate, gradient norm clipped to 1",
            "n_bins": len(counts),
            "n_episodes": len(bounds) - 1,
            "seconds": round(time.perf_counter() - started, 1),
        },
        "val_r2_per_epoch": np.mean(histories, axis=0).tolist() if validation is not None else [],
    }
    stacked = {name: torch.stack([m[name] for m in members]) for name in _PARAMETERS}
    return GRUDecoder(card, stacked)


def _train(data, n_units: int, config: GRUConfig, validation, norm, label: str, progress: bool):
    """One member trained on the padded episodes ``data``; it and its validation R² per epoch."""
    x, y, mask = data
    torch.manual_seed(config.seed)
    net = _Network(n_units, config.hidden, config.input_dropout).to(x.device)
    optimiser = torch.optim.AdamW(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    n_batches = -(-len(x) // config.batch_size)
    schedule = torch.optim.lr_scheduler.OneCycleLR(
        optimiser, max_lr=config.lr, total_steps=config.epochs * n_batches
    )
    generator = torch.Generator().manual_seed(config.seed)
    history = []
    epochs = tqdm(range(config.epochs), desc=label, unit="epoch", disable=not progress)
    for _ in epochs:
        net.train()
        for batch in torch.randperm(len(x), generator=generator).split(config.batch_size):
            batch = batch.to(x.device)
            longest = int(mask[batch].sum(dim=1).max())
            weight = mask[batch, :longest, None]
            error = (net(x[batch, :longest]) - y[batch, :longest]) ** 2
            loss = (error * weight).sum() / (2 * weight.sum())
            optimiser.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(net.parameters(), 1.0)
            optimiser.step()
            schedule.step()
        if validation is not None:
            history.append(_score(net, validation, norm, n_units, config))
            epochs.set_postfix(val_r2=f"{history[-1]:.3f}")
    return net.eval(), history


def _score(net: _Network, validation: tuple, norm: dict, n_units: int, config: GRUConfig) -> float:
    """R² of one member (as a one-member decoder) on ``validation``."""
    state = {name: t.detach().cpu()[None] for name, t in net.state_dict().items()}
    card = {"n_units": n_units, "hidden": config.hidden, "members": 1, "normalisation": norm}
    decoder = GRUDecoder(card, state)
    counts, velocity, starts = validation
    return r2_score(np.asarray(velocity), decoder.predict(counts, starts))

"""The paper's MLP decoder: the last ``window_bins`` bins of counts of every unit -> hand velocity now.

Network: flattened window (oldest bin first, ``window_bins * n_units`` inputs) -> 256 -> ReLU
-> 128 -> ReLU -> 2 (the paper's sizes). The shipped decoder averages ``members`` such networks trained from
different initialisations (an ensemble: each network's errors on movement it never saw are
partly its own, so the average generalises better); the members are stored folded into one
network of the same form, ``members`` times wider, whose second layer is block-diagonal and
whose output layer averages, so running, streaming and ONNX export see one MLP. Inputs are
counts standardised per unit, outputs velocity standardised per axis; both statistics live
in the card. The paper trains a 50-bin (1 s) window with MSE,
Adam, lr 1e-4, batch 200, ~12 epochs (``PAPER_MLP``). The shipped recipe reads 2 s
through eight learned temporal filters per unit (a long window for slow movement without the
weights to learn a trial's time course; stored as filters, unfolded over the window on
loading), three members of 512-256, and is distilled from the GRU: its targets are the
velocity the GRU decodes on the training trials, which holds only what the spikes tell and
which a network without memory learns more easily than the recorded velocity (``jenkins train
decoder``'s ``--teacher``; measured per movement kind in the card), and on the spikes of
``unlabeled`` sessions of the same units (``--unlabeled``): the wider, longer network needs
more spiking than the labelled trials hold to learn the teacher's slow integration.
Training is torch; inference is numpy with the normalisation folded into the first and last
layers, so zero padding stays zero counts and the streaming first layer only reads the
weights of units that fired (see ``windows``). Weights are stored in float16 (half the
file); the decoder always runs the stored weights.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from jenkins_env.constants import BIN_S, DECODER_WINDOW_BINS
from jenkins_env.decoders.base import (
    StackedEpisodes,
    WindowedLinearDecoder,
    readout_refit_card,
    refit_readout,
    session_episodes,
    stack_episodes,
    standardisation,
    training_device,
)
from jenkins_env.decoders.windows import (
    WINDOW_RULE,
    StreamingFilteredLinear,
    check_counts,
    pad_trials,
    trial_bounds,
    window_rows,
    windowed_linear,
)
from jenkins_env.errors import CheckpointError
from jenkins_env.evaluation.metrics import r2_score

STORED_DTYPE = torch.float16


@dataclass(frozen=True)
class MLPConfig:
    """Training settings; the defaults are the shipped recipe, ``PAPER_MLP`` the paper's.

    ``window_bins``: bins of history read (the newest last; 100 = 2 s). ``dropout``:
    probability of zeroing a hidden unit while training. ``weight_decay``: Adam's L2 penalty.
    ``cosine_lr``: anneal the learning rate from ``lr`` to zero over the run (per batch).
    ``members``: networks of ``hidden`` trained with seeds ``seed``, ``seed + 1``, ... whose
    outputs are averaged (see the module doc); ``hidden`` is one member's.
    ``temporal_filters``: 0, or K: each member reads its window through K learned temporal
    filters shared by every unit (K x units inputs instead of window x units), so a long window
    costs few weights (stored as ``0.filters``; the decoder unfolds them over the window).
    ``teacher``: None to fit the recorded velocity, or a decoder (name or folder) whose decoded
    velocity on the training trials is the target (distillation; validation scores stay
    against the recorded velocity). The shipped MLP's teacher is the GRU ``jenkins train
    decoder`` fits in the same run; the default here is None, so a fit needs no other model.
    ``unlabeled``: NWB sessions of the same units whose every trial the teacher also decodes
    for the MLP to learn from (their recorded velocity is not used): more spiking to learn
    the teacher's mapping from than the labelled trials hold. Needs a teacher; the shipped MLP
    reads a longer simulation of the embedded session's units (see ``jenkins train decoder``).
    ``labelled``: NWB sessions of the same units whose every trial is fit with its recorded
    velocity, after the training trials (and never distilled): e.g. a calibration block of the
    task the decoder will run, as ``jenkins generate --trajectory reaches:N`` writes one.
    """

    hidden: tuple[int, int] = (512, 256)
    epochs: int = 6
    lr: float = 1e-3
    batch_size: int = 200
    seed: int = 0
    device: str = "cpu"
    window_bins: int = 100
    dropout: float = 0.5
    weight_decay: float = 1e-3
    cosine_lr: bool = True
    members: int = 3
    temporal_filters: int = 8
    teacher: str | None = None
    unlabeled: tuple[str, ...] = ()
    labelled: tuple[str, ...] = ()

    def __post_init__(self):
        if len(self.hidden) != 2 or min(self.hidden) < 1:
            raise ValueError(f"hidden must be two positive layer sizes, got {self.hidden}")
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0:
            raise ValueError("epochs and batch_size must be >= 1 and lr > 0")
        if self.device not in ("cpu", "cuda") and not self.device.startswith("cuda:"):
            raise ValueError(f"device must be 'cpu' or 'cuda[:N]', got {self.device!r}")
        if self.members < 1:
            raise ValueError(f"members must be >= 1, got {self.members}")
        if self.window_bins < 1:
            raise ValueError(f"window_bins must be >= 1, got {self.window_bins}")
        if not 0 <= self.temporal_filters <= self.window_bins:
            raise ValueError(
                f"temporal_filters must be 0 (none) or at most window_bins "
                f"({self.window_bins}), got {self.temporal_filters}"
            )
        if not 0 <= self.dropout < 1 or self.weight_decay < 0:
            raise ValueError(
                f"dropout must be in [0, 1) and weight_decay >= 0, got {self.dropout}, "
                f"{self.weight_decay}"
            )
        object.__setattr__(self, "unlabeled", tuple(str(path) for path in self.unlabeled))
        object.__setattr__(self, "labelled", tuple(str(path) for path in self.labelled))
        if self.unlabeled and self.teacher is None:
            raise ValueError(
                "unlabeled sessions need a teacher to decode them (teacher='gru' in jenkins "
                "train decoder, or a decoder folder); without one, fit the labelled trials only"
            )

    def fit(self, episodes, validation=None, progress: bool = False) -> MLPDecoder:
        """An MLP trained on ``episodes``; ``validation`` episodes are scored after every epoch."""
        train, unlabeled = stack_episodes(episodes), []
        if self.teacher is not None:
            train, unlabeled = with_sessions(train, self.unlabeled, "unlabeled")
            train = distilled(train, self.teacher)
        train, labelled = with_sessions(train, self.labelled, "labelled")
        val = None if validation is None else stack_episodes(validation, "validation").arrays()
        decoder = fit_mlp(*train.arrays(), self, val, progress)
        if unlabeled:
            decoder.card["unlabeled_data"] = unlabeled
        if labelled:
            decoder.card["labelled_data"] = labelled
        return decoder


SAME_UNITS_MIN_RATE_CORRELATION = 0.9
"""Unit mean rates of two sessions of the same units correlate above this (other neurons do
not: the order of units is then arbitrary)."""


def with_sessions(train: StackedEpisodes, paths, what: str) -> tuple[StackedEpisodes, list[dict]]:
    """``train`` followed by every trial of the NWB sessions at ``paths`` (``what`` they are, for
    the errors), and what a card says of each session; ``ValueError`` for a session of other
    units."""
    from jenkins_env.data import read_session

    parts, described = [train], []
    for path in paths:
        session = read_session(path)
        if session.n_units != train.n_units:
            raise ValueError(
                f"{what} session {path} has {session.n_units} units, the training trials "
                f"{train.n_units}; give a recording (or simulation) of the same units"
            )
        rates = session.counts.mean(axis=0), train.counts.mean(axis=0)
        correlation = float(np.corrcoef(*rates)[0, 1])
        if not correlation > SAME_UNITS_MIN_RATE_CORRELATION:
            raise ValueError(
                f"{what} session {path}: its units' mean rates correlate {correlation:.2f} "
                f"with the training trials' (same units: above {SAME_UNITS_MIN_RATE_CORRELATION}), "
                "so it holds other neurons; give a recording (or simulation) of the same units"
            )
        parts.append(stack_episodes(session_episodes(session), f"{what} session {path}"))
        described.append(session.described())
    if len(parts) == 1:
        return train, described
    offsets = np.cumsum([0] + [len(part.counts) for part in parts])
    return StackedEpisodes(
        counts=np.concatenate([part.counts for part in parts]),
        velocity=np.concatenate([part.velocity for part in parts]),
        starts=np.concatenate(
            [part.starts[:-1] + offset for part, offset in zip(parts, offsets[:-1], strict=True)]
            + [offsets[-1:]]
        ).astype(np.int64),
    ), described


def distilled(episodes, teacher: str):
    """``episodes`` with their velocity replaced by what decoder ``teacher`` decodes from them."""
    from jenkins_env.decoders.loading import load_decoder

    decoder = load_decoder(teacher)
    if decoder.n_units != episodes.n_units:
        raise ValueError(
            f"teacher {teacher!r} decodes {decoder.n_units} units, the episodes have "
            f"{episodes.n_units}; give a teacher fitted on the same session"
        )
    return replace(episodes, velocity=decoder.predict(episodes.counts, episodes.starts))


PAPER_MLP = MLPConfig(
    epochs=12,
    lr=1e-4,
    window_bins=DECODER_WINDOW_BINS,
    dropout=0.0,
    weight_decay=0.0,
    cosine_lr=False,
    members=1,
    temporal_filters=0,
    hidden=(256, 128),
)
"""The paper's settings: one network, 50-bin (1 s) window, Adam lr 1e-4 for 12 epochs, no
regularisation."""


def build_network(n_inputs: int, hidden: tuple[int, int], dropout: float = 0.0) -> nn.Sequential:
    """The paper's MLP on a flattened, standardised window (dropout after each hidden ReLU)."""

    def activation() -> nn.Module:
        # ReLU and dropout share one slot, so the parameter names (0., 2., 4.) never change.
        return nn.Sequential(nn.ReLU(), nn.Dropout(dropout)) if dropout else nn.ReLU()

    return nn.Sequential(
        nn.Linear(n_inputs, hidden[0]),
        activation(),
        nn.Linear(hidden[0], hidden[1]),
        activation(),
        nn.Linear(hidden[1], 2),
    )


class _TemporalFiltersMLP(nn.Module):
    """:func:`build_network` on ``k`` learned temporal filters of each unit's window."""

    def __init__(self, n_units: int, window_bins: int, k: int, hidden, dropout: float):
        super().__init__()
        self.n_units, self.window_bins = n_units, window_bins
        self.filters = nn.Parameter(torch.randn(k, window_bins) / math.sqrt(window_bins))
        self.net = build_network(k * n_units, hidden, dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x.view(len(x), self.window_bins, self.n_units)
        return self.net(torch.einsum("btu,kt->bku", x, self.filters).flatten(1))

    def stored_state(self) -> dict[str, torch.Tensor]:
        """The stored layout: ``0.filters`` (k, window) beside the network's own tensors."""
        return {"0.filters": self.filters.detach(), **self.net.state_dict()}


def unfiltered_first_layer(weight: np.ndarray, filters: np.ndarray, n_units: int) -> np.ndarray:
    """A first layer on ``k`` temporal filters, ``weight`` (H, k * U), as one on the whole
    window: (H, window * U), oldest bin first."""
    by_filter = weight.reshape(len(weight), len(filters), n_units)
    return np.einsum("hku,kt->htu", by_filter, filters).reshape(len(weight), -1)


def filtered_stream(params: dict, card: dict, n_units: int, bias: np.ndarray):
    """The streaming first layer of a filtered MLP in filter space (one block per member: a
    folded ensemble's member reads only its own filters)."""
    filters, weight = params["0.filters"], params["0.weight"]
    members = card.get("training", {}).get("members", 1)
    k, per_member = len(filters) // members, len(weight) // members
    std = np.asarray(card["normalisation"]["count_std"], dtype=float)
    by_filter = (weight.reshape(len(weight), len(filters), n_units) / std).reshape(
        members, per_member, members, k, n_units
    )
    if any(np.any(np.delete(by_filter[m], m, axis=1)) for m in range(members)):
        raise CheckpointError(
            f"the MLP's first layer reads other members' filters, so it is not {members} "
            "folded members as its card says; the checkpoint is damaged: re-train it"
        )
    own = np.stack([by_filter[m, :, m] for m in range(members)])
    return StreamingFilteredLinear(
        own.astype(np.float32),
        filters.reshape(members, k, -1).astype(np.float32),
        bias.astype(np.float32),
    )


def _member_network(n_units: int, config: MLPConfig) -> nn.Module:
    if config.temporal_filters:
        return _TemporalFiltersMLP(
            n_units, config.window_bins, config.temporal_filters, config.hidden, config.dropout
        )
    return build_network(n_units * config.window_bins, config.hidden, config.dropout)


def _stored_state(net: nn.Module) -> dict[str, torch.Tensor]:
    return net.stored_state() if isinstance(net, _TemporalFiltersMLP) else net.state_dict()


class MLPDecoder(WindowedLinearDecoder):
    """The paper's MLP; ``predict`` and ``step`` share the folded float32 weights."""

    kind = "mlp"

    def __init__(self, card: dict, weights: dict[str, torch.Tensor]):
        super().__init__(card)
        norm = card["normalisation"]
        self._state = {name: t.detach().to(STORED_DTYPE) for name, t in weights.items()}
        u, w = self.n_units, self.window_bins
        hidden = tuple(card["hidden"])
        filters = self._state.get("0.filters")
        n_inputs = w * u if filters is None else len(filters) * u
        expected = {
            **({} if filters is None else {"0.filters": (len(filters), w)}),
            "0.weight": (hidden[0], n_inputs),
            "0.bias": (hidden[0],),
            "2.weight": (hidden[1], hidden[0]),
            "2.bias": (hidden[1],),
            "4.weight": (2, hidden[1]),
            "4.bias": (2,),
        }
        shapes = {name: tuple(t.shape) for name, t in self._state.items()}
        if shapes != expected:
            raise CheckpointError(
                f"MLP weights {shapes} do not match the card (n_units={u}, window_bins={w}, "
                f"hidden={list(hidden)}); the checkpoint is damaged: re-train it"
            )
        params = {name: t.double().numpy() for name, t in self._state.items()}
        count_mean = np.asarray(norm["count_mean"], dtype=float)
        count_std = np.asarray(norm["count_std"], dtype=float)
        vel_mean = np.asarray(norm["velocity_mean"], dtype=float)
        vel_std = np.asarray(norm["velocity_std"], dtype=float)
        weight = params["0.weight"]
        if filters is not None:
            weight = unfiltered_first_layer(weight, params["0.filters"], u)
        # First layer on raw counts: W x_std + b = (W / std) counts + (b - (W / std) mean).
        first = weight.reshape(hidden[0], w, u) / count_std
        bias1 = params["0.bias"] - np.einsum("hwu,u->h", first, count_mean)
        by_lag = first[:, ::-1, :].transpose(1, 2, 0)  # (lag, unit, hidden), lag 0 = newest
        self._w2 = _diagonal_blocks(
            params["2.weight"].T.astype(np.float32), card.get("training", {}).get("members", 1)
        )
        self._b2 = params["2.bias"].astype(np.float32)
        self._w3 = np.ascontiguousarray(params["4.weight"].T * vel_std, dtype=np.float32)
        self._b3 = (params["4.bias"] * vel_std + vel_mean).astype(np.float32)
        stream = None if filters is None else filtered_stream(params, card, u, bias1)
        by_lag = np.ascontiguousarray(by_lag, dtype=np.float32)
        self._set_filter(by_lag, bias1.astype(np.float32), stream)

    def weights(self) -> dict[str, torch.Tensor]:
        return dict(self._state)

    def config(self) -> MLPConfig:
        training = self.card.get("training", {})
        settings = {f.name: training[f.name] for f in fields(MLPConfig) if f.name in training}
        members = settings.get("members", 1)
        one = [size // members for size in self.card["hidden"]]  # a member's layers
        settings.update(hidden=tuple(one), members=members, window_bins=self.window_bins)
        return MLPConfig(**settings)

    def _refit(self, stacked, validation, progress: bool) -> MLPDecoder:
        """This MLP with its readout refit on ``stacked`` (:func:`base.refit_readout`); this
        one is unchanged. ``validation`` and ``progress`` are not needed by a closed-form fit."""
        counts, velocity, starts = stacked.arrays()
        first = windowed_linear(*self._batch(counts, starts), self._by_lag, self._bias)
        readout, bias = refit_readout(self._features(first), velocity)
        norm = self.card["normalisation"]
        std, mean = np.asarray(norm["velocity_std"]), np.asarray(norm["velocity_mean"])
        weights = dict(self._state)
        weights["4.weight"] = torch.from_numpy((readout / std).T.astype(np.float32))
        weights["4.bias"] = torch.from_numpy(((bias - mean) / std).astype(np.float32))
        return MLPDecoder(readout_refit_card(self.card, len(velocity), len(starts) - 1), weights)

    def _features(self, first: np.ndarray) -> np.ndarray:
        """The last hidden layer's activations for the first layer's outputs ``first``."""
        members, size, _ = self._w2.shape
        by_member = np.maximum(first, 0).reshape(-1, members, size).transpose(1, 0, 2)
        hidden = (by_member @ self._w2).transpose(1, 0, 2).reshape(*first.shape[:-1], -1)
        return np.maximum(hidden + self._b2, 0)

    def _head(self, first: np.ndarray) -> np.ndarray:
        return (self._features(first) @ self._w3 + self._b3).astype(float)

    def torch_module(self) -> nn.Module:
        """The stored network with its normalisation: raw window ``(B, 50, U)`` -> ``(B, 2)`` m/s."""
        return _RawWindowMLP(self.card, self._state)


class _RawWindowMLP(nn.Module):
    def __init__(self, card: dict, state: dict[str, torch.Tensor]):
        super().__init__()
        norm = card["normalisation"]
        state = {name: t.float() for name, t in state.items()}
        filters = state.pop("0.filters", None)
        self.register_buffer("filters", filters)  # None: every bin has weights of its own
        n_inputs = card["n_units"] * (card["window_bins"] if filters is None else len(filters))
        self.net = build_network(n_inputs, tuple(card["hidden"]))
        self.net.load_state_dict(state)
        for name in ("count_mean", "count_std", "velocity_mean", "velocity_std"):
            self.register_buffer(name, torch.tensor(norm[name], dtype=torch.float32))

    def forward(self, window: torch.Tensor) -> torch.Tensor:
        x = (window - self.count_mean) / self.count_std
        if self.filters is not None:
            x = torch.einsum("btu,kt->bku", x, self.filters)
        return self.net(x.flatten(1)) * self.velocity_std + self.velocity_mean


class _Windows:
    """Standardised, episode-padded counts on the device, sliced into flattened windows."""

    def __init__(self, counts, velocity, trial_starts, norm, device, window_bins):
        counts = check_counts(counts, counts.shape[1], ndim=2)
        bounds = trial_bounds(trial_starts, len(counts))
        mean = np.asarray(norm["count_mean"])
        std = np.asarray(norm["count_std"])
        standard = ((counts - mean) / std).astype(np.float32)
        fill = (-mean / std).astype(np.float32)  # zero counts, standardised
        padded, rows = pad_trials(standard, bounds, fill, window_bins)
        self.padded = torch.from_numpy(padded).to(device)
        self.windows = torch.from_numpy(window_rows(rows, window_bins)).to(device)
        target = (velocity - norm["velocity_mean"]) / np.asarray(norm["velocity_std"])
        self.target = torch.from_numpy(target.astype(np.float32)).to(device)
        self.velocity = velocity

    def __len__(self) -> int:
        return len(self.target)

    def inputs(self, index: torch.Tensor) -> torch.Tensor:
        return self.padded[self.windows[index.to(self.windows.device)]].flatten(1)


def fit_mlp(
    counts: np.ndarray,
    velocity: np.ndarray,
    trial_starts,
    config: MLPConfig = MLPConfig(),
    validation: tuple | None = None,
    progress: bool = False,
) -> MLPDecoder:
    """Train the MLP on ``counts (T, U)`` -> ``velocity (T, 2)`` m/s, episodes at ``trial_starts``.

    ``config.members`` networks are trained (seeds ``config.seed + i``) and folded into one
    (see the module doc). ``validation`` is ``(counts, velocity, trial_starts)`` scored after
    every epoch (the card keeps the members' mean per epoch). Deterministic for a given
    ``config.seed`` on the CPU.
    """
    velocity = np.asarray(velocity, dtype=float)
    n_units = counts.shape[1]
    norm = standardisation(np.asarray(counts, dtype=float), velocity)
    device = training_device(config.device)
    window = config.window_bins
    train = _Windows(counts, velocity, trial_starts, norm, device, window)
    val = _Windows(*validation, norm, device, window) if validation is not None else None
    states, histories = [], []
    for i in range(config.members):
        torch.manual_seed(config.seed + i)
        net = _member_network(n_units, config)
        label = "mlp" if config.members == 1 else f"mlp {i + 1}/{config.members}"
        member = replace(config, seed=config.seed + i)
        histories.append(_train(net, train, val, norm, member, label, progress))
        states.append(_stored_state(net))
    card = {
        "kind": "decoder/mlp",
        "n_units": n_units,
        "bin_s": BIN_S,
        "window_bins": window,
        "window_rule": WINDOW_RULE,
        "hidden": [size * config.members for size in config.hidden],
        "normalisation": norm,
        "training": {
            **asdict(config),
            "hidden": list(config.hidden),
            "loss": "mse",
            "optimiser": "adam",
            "n_bins": len(train),
            "n_episodes": len(trial_bounds(trial_starts, len(train))) - 1,
        },
        "weights_dtype": str(STORED_DTYPE).removeprefix("torch."),
        "val_r2_per_epoch": np.mean(histories, axis=0).tolist() if val is not None else [],
    }
    return MLPDecoder(card, {name: t.cpu() for name, t in _fold(states).items()})


def _train(net, train: _Windows, val, norm: dict, config: MLPConfig, label: str, progress: bool):
    """Train ``net`` in place (Adam, MSE, ``config``'s schedule); the validation R² per epoch."""
    generator = torch.Generator().manual_seed(config.seed)
    device = train.target.device
    net = net.to(device)
    optimiser = torch.optim.Adam(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    n_steps = config.epochs * -(-len(train) // config.batch_size)
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimiser,
        lambda step: 0.5 * (1 + math.cos(math.pi * step / n_steps)) if config.cosine_lr else 1.0,
    )
    history = []
    epochs = tqdm(range(config.epochs), desc=label, unit="epoch", disable=not progress)
    for _ in epochs:
        net.train()
        order = torch.randperm(len(train), generator=generator).to(device)
        for batch in order.split(config.batch_size):
            loss = nn.functional.mse_loss(net(train.inputs(batch)), train.target[batch])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            schedule.step()
        if val is not None:
            history.append(_score(net, val, norm))
            epochs.set_postfix(val_r2=f"{history[-1]:.3f}")
    return history


def _diagonal_blocks(weight: np.ndarray, members: int) -> np.ndarray:
    """A folded ensemble's second layer ``(in, out)`` as its members' blocks ``(members, in /
    members, out / members)``, so a step multiplies only those (a fifth of the work for five);
    one block when the layer is not block-diagonal."""
    rows, cols = weight.shape
    if members > 1 and rows % members == 0 and cols % members == 0:
        r, c = rows // members, cols // members
        blocks = np.stack(
            [weight[i * r : (i + 1) * r, i * c : (i + 1) * c] for i in range(members)]
        )
        if np.count_nonzero(weight) == np.count_nonzero(blocks):
            return np.ascontiguousarray(blocks)
    return np.ascontiguousarray(weight[None])


def _fold(states: list[dict]) -> dict[str, torch.Tensor]:
    """Member networks' state dicts -> one network averaging them (see the module doc)."""
    k = len(states)
    first = [s["0.weight"] for s in states]
    if "0.filters" in states[0]:
        # Each member's first layer reads only its own filters' outputs: block-diagonal.
        folded = {
            "0.filters": torch.cat([s["0.filters"] for s in states]),
            "0.weight": torch.block_diag(*first),
        }
    else:
        folded = {"0.weight": torch.cat(first)}
    return {
        **folded,
        "0.bias": torch.cat([s["0.bias"] for s in states]),
        "2.weight": torch.block_diag(*[s["2.weight"] for s in states]),
        "2.bias": torch.cat([s["2.bias"] for s in states]),
        "4.weight": torch.cat([s["4.weight"] for s in states], dim=1) / k,
        "4.bias": torch.stack([s["4.bias"] for s in states]).mean(dim=0),
    }


@torch.no_grad()
def _score(net: nn.Module, data: _Windows, norm: dict) -> float:
    net.eval()
    parts = [net(data.inputs(chunk)) for chunk in torch.arange(len(data)).split(4096)]
    predicted = (
        torch.cat(parts).cpu().double().numpy() * norm["velocity_std"] + norm["velocity_mean"]
    )
    return r2_score(data.velocity, predicted)

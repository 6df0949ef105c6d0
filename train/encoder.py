"""Fit the transformer (or the analytic) encoder to an NWB session (``jenkins train encoder``).

The transformer learns next-bin count classes from (previous counts, 40-bin look-ahead)
tokens with cross-entropy, on windows of ``2 * context`` bins drawn at random from the
chronological training split (trials back to back), under the same sliding attention window
as streaming generation. A growing share of the input counts is replaced by the model's own
samples (two-pass scheduled sampling), so the model learns to continue from what it
generated, not only from recorded spiking: that is what keeps long closed-loop runs stable.
A share of the windows (``--held-lookahead-fraction``) sees one velocity held for the whole
look-ahead instead of the planned future, as in the console and teleop where the future is
unknown, so the model renders a movement faithfully in both uses; the held velocity is the one
the counts encode, the neural lead (measured on the training split) ahead
(``held_lookahead_row`` in the card).
Training stops after ``--epochs`` or ``--max-minutes``; the best validation epoch is saved.
On the CPU the minutes are process CPU time (one thread: core-minutes), so the budget means
the same work on a busy shared machine; on a GPU they are wall-clock minutes.
"""

from __future__ import annotations

import math
import os
import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from ..checkpoint import Checkpoint, command_line, save_checkpoint
from ..constants import BIN_S, COUNT_CLASSES
from ..data.stats import neural_lead_s
from ..encoders.analytic import AnalyticEncoder, count_class_probs
from ..encoders.evaluate import generate, repeat_trials
from ..encoders.lookahead import lookahead_windows
from ..encoders.model import SpikeTransformer, TransformerConfig, class_targets
from ..encoders.streaming import TransformerEncoder
from ..errors import JenkinsError
from .tokens import TokenStream, class_metrics, evaluate, marginal_log_probs, marginal_loss

FREE_RUN_STREAMS = 8
FREE_RUN_BINS = 1500
FREE_RUN_WINDOW_S = 5.0
"""Free-running check per epoch: 8 streams of 30 s, population rate in 5 s windows."""

MACHINE_NOTE = (
    "shipped weights: OMP_NUM_THREADS=1 (one core) on a shared 2-core CPU machine, no GPU; "
    "the paper trained ~4 h on a 12 GB GPU on real data"
)


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings; the defaults are the shipped recipe (``models/encoder/card.json``).

    The paper: lr 5e-4, no weight decay.
    """

    epochs: int = 400
    max_minutes: float = 15.0
    batch_size: int = 16
    lr: float = 5e-4
    weight_decay: float = 0.0
    sampled_fraction: float = 0.5
    held_lookahead_fraction: float = 0.25
    free_run_bound: float = 0.2
    seed: int = 0
    device: str = "cpu"

    def __post_init__(self):
        if self.epochs < 1 or self.batch_size < 1:
            raise ValueError("epochs and batch_size must be positive")
        if not self.max_minutes > 0 or not self.lr > 0:
            raise ValueError("max_minutes and lr must be positive")
        for name in ("sampled_fraction", "held_lookahead_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not self.free_run_bound > 0:
            raise ValueError(f"free_run_bound must be positive, got {self.free_run_bound}")


def free_run_deviation(model: SpikeTransformer, stream: TokenStream, seed: int) -> float:
    """Largest ``|generated population rate / recorded - 1|`` over ``FREE_RUN_WINDOW_S``
    windows of ``stream``'s movements (the same windows recorded and generated), when the model
    runs on its own samples (streaming, as every user runs it) with the planned and with the
    held look-ahead (``FREE_RUN_STREAMS`` streams of ``FREE_RUN_BINS`` bins each)."""
    cpu_model = SpikeTransformer(model.cfg)
    cpu_model.load_state_dict({k: v.detach().cpu() for k, v in model.state_dict().items()})
    encoder = TransformerEncoder(cpu_model.eval(), {"n_units": model.cfg.n_units})
    velocity = stream.lookahead[:, 0].numpy()
    planned = lookahead_windows(repeat_trials(velocity, FREE_RUN_BINS))
    held = np.repeat(planned[:, :1], planned.shape[1], axis=1)
    window = int(round(FREE_RUN_WINDOW_S / BIN_S))
    n_windows = FREE_RUN_BINS // window
    # Classes stand for the recorded counts (8 for 8 or more, rare enough not to matter).
    recorded = repeat_trials(stream.targets.numpy(), FREE_RUN_BINS)[: n_windows * window]
    recorded_rate = recorded.reshape(n_windows, -1).mean(axis=1)
    worst = 0.0
    for ahead in (planned, held):
        counts = generate(encoder, ahead, FREE_RUN_STREAMS, seed, progress=False)
        rate = counts[:, : n_windows * window].reshape(FREE_RUN_STREAMS, n_windows, -1).mean(-1)
        worst = max(worst, float(np.abs(rate / np.maximum(recorded_rate, 1e-9) - 1).max()))
    return worst


def mix_in_samples(model, prev, ahead, fraction: float):
    """Replace a ``fraction`` of the input bins by counts the model samples for those bins."""
    with torch.no_grad():
        logits = model(prev, ahead)
        sampled = torch.distributions.Categorical(logits=logits).sample().float()
    shifted = torch.cat([prev[:, :1], sampled[:, :-1]], dim=1)
    replace = torch.rand(prev.shape[:2] + (1,), device=prev.device) < fraction
    return torch.where(replace, shifted, prev)


def train_transformer(
    model_cfg, cfg: TrainConfig, train: TokenStream, val: TokenStream, log=None, on_best=None
):
    """Train; return ``(model, history, summary)`` with the best epoch's weights loaded.

    The best epoch has the lowest validation loss among the epochs whose free-running
    generation stays within ``cfg.free_run_bound`` of the data's population rate (see
    :func:`free_run_deviation`); until one does, the epoch that deviates least. A model can
    fit the next bin well from recorded history and still excite itself into bursts when fed
    its own samples, so the loss alone does not pick a usable generator.
    ``on_best(model, history)`` runs whenever the best epoch changes (e.g. to save).
    """
    torch.manual_seed(cfg.seed)
    generator = torch.Generator().manual_seed(cfg.seed)
    device = torch.device(cfg.device)
    model = SpikeTransformer(model_cfg)
    velocity = train.lookahead[:, 0]
    model.set_velocity_stats(velocity.mean(0), velocity.std(0))
    with torch.no_grad():  # start from each unit's marginal count distribution
        model.head.bias.copy_(marginal_log_probs(train).reshape(-1))
        model.head.weight.mul_(0.1)
    model.to(device)
    optimiser = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    length = 2 * model_cfg.context
    if len(train) <= length or len(val) < length:
        raise JenkinsError(
            f"the training ({len(train)} bins) and validation ({len(val)} bins) splits must be "
            f"longer than {length} bins (2 x context); use more trials or a smaller --context"
        )
    steps_per_epoch = max(1, len(train) // (length * cfg.batch_size))
    budget_s = cfg.max_minutes * 60.0
    warmup_steps = min(200, max(1, cfg.epochs * steps_per_epoch // 10))
    clock = time.process_time if device.type == "cpu" else time.monotonic
    started, wall_started = clock(), time.monotonic()
    best, best_state, history, step = (2, math.inf), None, [], 0
    for epoch in range(1, cfg.epochs + 1):
        model.train()
        losses = []
        for _ in range(steps_per_epoch):
            progress = max(step / (cfg.epochs * steps_per_epoch), (clock() - started) / budget_s)
            warm = min(1.0, (step + 1) / warmup_steps)
            for group in optimiser.param_groups:
                group["lr"] = (
                    cfg.lr * warm * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(progress, 1.0))))
                )
            starts = torch.randint(0, len(train) - length, (cfg.batch_size,), generator=generator)
            held = torch.rand(cfg.batch_size, generator=generator) < cfg.held_lookahead_fraction
            prev, ahead, target = train.windows(starts, length, device, held)
            fraction = cfg.sampled_fraction * min(1.0, 2.0 * progress)
            if fraction > 0:
                prev = mix_in_samples(model, prev, ahead, fraction)
            logits = model(prev, ahead)
            loss = F.cross_entropy(logits.reshape(-1, COUNT_CLASSES), target.reshape(-1))
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            optimiser.step()
            losses.append(loss.item())
            step += 1
        metrics = evaluate(model, val, device)
        deviation = free_run_deviation(model, val, cfg.seed)
        minutes = (clock() - started) / 60
        history.append(
            {
                "epoch": epoch,
                "train_loss": float(np.mean(losses)),
                "val_loss": metrics["loss"],
                "free_run_deviation": deviation,
                "minutes": minutes,
            }
        )
        if log:
            log(
                f"epoch {epoch}: train {np.mean(losses):.4f} val {metrics['loss']:.4f} "
                f"free-run deviation {deviation:.3f} ({minutes:.1f} min)"
            )
        stable = deviation <= cfg.free_run_bound
        key = (0, metrics["loss"]) if stable else (1, deviation)
        if key < best:
            best = key
            best_state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
            if on_best:
                on_best(model, history)
        if minutes >= cfg.max_minutes:
            break
    model.load_state_dict(best_state)
    model.to("cpu").eval()
    best_epoch = int(np.argmin([_selection_key(h, cfg.free_run_bound) for h in history]) + 1)
    summary = {
        "epochs_run": len(history),
        "steps": step,
        "minutes": (clock() - started) / 60,
        "minutes_clock": "process CPU time" if device.type == "cpu" else "wall clock",
        "wall_minutes": (time.monotonic() - wall_started) / 60,
        "best_epoch": best_epoch,
        "best_epoch_rule": f"lowest val_loss with free_run_deviation <= {cfg.free_run_bound}, "
        "else the lowest free_run_deviation",
    }
    return model, history, summary


def _selection_key(entry: dict, bound: float) -> float:
    """One number ordering epochs as ``train_transformer`` picks them (stable ones first)."""
    stable = entry["free_run_deviation"] <= bound
    return entry["val_loss"] if stable else 1e6 + entry["free_run_deviation"]


def machine_description(device: str) -> str:
    gpu = (
        torch.cuda.get_device_name(0)
        if device.startswith("cuda") and torch.cuda.is_available()
        else "none"
    )
    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores visible, "
        f"{torch.get_num_threads()} torch threads, GPU: {gpu}"
    )


def data_card(session, path) -> dict:
    """The training data as a card records it: its fingerprint, and its file as a path relative
    to the cache or the package (``relative_to``), or only the file name when it lies elsewhere,
    never an absolute path of this machine."""
    from .. import __file__ as package_init
    from ..resources import cache_dir

    file = Path(path).resolve()
    roots = {"cache": cache_dir(), "package": Path(package_init).parent}
    where = {"relative_to": None, "path": file.name}
    for name, root in roots.items():
        if file.is_relative_to(root.resolve()):
            where = {"relative_to": name, "path": file.relative_to(root.resolve()).as_posix()}
            break
    return {
        **where,
        "fingerprint": session.fingerprint,
        "n_trials": session.n_trials,
        "n_bins": session.n_bins,
    }


def train_encoder(
    path,
    out: Path,
    training: TrainConfig | None = None,
    architecture: dict | None = None,
    *,
    seed: int = 0,
    log=None,
) -> tuple[Checkpoint, dict]:
    """Fit an encoder to the NWB session at ``path``, save it into ``out``; it and its metrics.

    ``training`` None fits the analytic encoder; otherwise the transformer, trained with
    ``training`` (whose seed it uses), its shape ``architecture`` (``TransformerConfig``
    fields other than ``n_units``, which the session gives). ``log(line)`` hears each epoch.
    """
    from ..data import read_session, split_session

    session = read_session(path)
    splits = split_session(session)
    common = {
        "n_units": session.n_units,
        "bin_s": session.bin_s,
        "data": data_card(session, path),
        "split": {name: split.n_trials for name, split in splits.items()},
        "command": command_line(),
        "seed": seed if training is None else training.seed,
    }
    if training is None:
        checkpoint, metrics = fit_analytic(splits, common)
    else:
        checkpoint, metrics = fit_transformer(
            splits, common, training, architecture or {}, log, out
        )
    save_checkpoint(out, checkpoint)
    return checkpoint, metrics


def fit_analytic(splits, common: dict):
    train, val = splits["train"], splits["val"]
    encoder = AnalyticEncoder.fit(train.counts, train.velocity, card=common)
    ahead = lookahead_windows(val.velocity)
    probs = count_class_probs(encoder.rates(ahead), encoder.alpha)
    metrics = class_metrics(
        torch.as_tensor(np.log(np.maximum(probs, 1e-12))),
        class_targets(torch.as_tensor(val.counts)),
    )
    val_metrics = {
        "val_loss": metrics["loss"],
        "val_accuracy": metrics["accuracy"],
        "val_accuracy_per_class": metrics["accuracy_per_class"],
    }
    encoder.card["metrics"] = val_metrics
    return encoder.to_checkpoint(), val_metrics


def fit_transformer(splits, common: dict, cfg: TrainConfig, architecture: dict, log, out):
    model_cfg = TransformerConfig(n_units=common["n_units"], **architecture)
    held_row = min(
        int(round(neural_lead_s(splits["train"]) / splits["train"].bin_s)), model_cfg.lookahead - 1
    )
    train = TokenStream.from_arrays(splits["train"].counts, splits["train"].velocity, held_row)
    val = TokenStream.from_arrays(splits["val"].counts, splits["val"].velocity, held_row)
    common = {**common, "held_lookahead_row": held_row}

    def save_progress(model, history):  # a usable checkpoint even if training is cut short
        card = transformer_card(model, cfg, common, {"in_progress": True, "history": history}, {})
        save_checkpoint(out, Checkpoint(card=card, weights=dict(model.state_dict())))

    model, history, summary = train_transformer(model_cfg, cfg, train, val, log, save_progress)
    final = evaluate(model, val, "cpu")
    metrics = {
        "val_loss": final["loss"],
        "val_loss_held_lookahead": evaluate(model, val, "cpu", held=True)["loss"],
        "val_loss_marginal_baseline": marginal_loss(train, val),
        "val_accuracy": final["accuracy"],
        "val_accuracy_per_class": final["accuracy_per_class"],
    }
    card = transformer_card(model, cfg, common, {**summary, "history": history}, metrics)
    return Checkpoint(card=card, weights=dict(model.state_dict())), {**metrics, "training": summary}


def transformer_card(model, cfg: TrainConfig, common: dict, training: dict, metrics: dict) -> dict:
    model_cfg = model.cfg
    return {
        "kind": "encoder/transformer",
        **common,
        "lookahead_bins": model_cfg.lookahead,
        "count_classes": COUNT_CLASSES,
        "config": model_cfg.to_dict(),
        "input_transform": "counts: log1p(min(c, 8)); look-ahead: (v - velocity_mean) / velocity_std",
        "velocity_mean": model.velocity_mean.tolist(),
        "velocity_std": model.velocity_std.tolist(),
        "temperature": 1.0,
        "training": {
            **asdict(cfg),
            **training,
            "machine": machine_description(cfg.device),
            "budget": MACHINE_NOTE,
        },
        "metrics": metrics,
    }

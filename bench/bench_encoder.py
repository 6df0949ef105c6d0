"""Encoder speed on one thread: the streaming step against re-running a 200-bin context.

* ``streaming_ms_per_bin``: ``TransformerEncoder.step`` (cached keys/values, sampling
  included) for one stream.
* ``full_context_ms_per_bin``: the original approach, one forward pass over the last 200
  bins per generated bin, measured on the same model in the same run.
* ``batched_64_ms_per_stream``: one step of 64 parallel streams, divided by 64.
* ``onnxruntime_ms_per_bin``: the shipped ``models/onnx/encoder.onnx`` step (when present).
"""

from __future__ import annotations

import time

import numpy as np
import torch

from jenkins_env.constants import LOOKAHEAD_BINS, N_UNITS_JENKINS
from jenkins_env.encoders import TransformerEncoder
from jenkins_env.encoders.model import SpikeTransformer, TransformerConfig
from jenkins_env.resources import model_path

ORIGINAL_CONTEXT = 200


def shipped_model() -> tuple[SpikeTransformer, dict, str]:
    """The shipped transformer, or an untrained one of the default size (same cost)."""
    from jenkins_env.checkpoint import load_checkpoint
    from jenkins_env.encoders.model import model_from_checkpoint

    folder = model_path("encoder")
    if (folder / "weights.pt").is_file():
        checkpoint = load_checkpoint(folder, kind="encoder/transformer")
        return model_from_checkpoint(checkpoint), checkpoint.card, "shipped weights"
    cfg = TransformerConfig(n_units=N_UNITS_JENKINS)
    card = {"kind": "encoder/transformer", "config": cfg.to_dict()}
    return SpikeTransformer(cfg).eval(), card, "untrained, default size"


def per_call_ms(fn, calls: int) -> float:
    for _ in range(max(3, calls // 10)):
        fn()
    started = time.perf_counter()
    for _ in range(calls):
        fn()
    return 1e3 * (time.perf_counter() - started) / calls


def run(ctx) -> dict:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _measure(ctx)
    finally:
        torch.set_num_threads(threads)


def _measure(ctx) -> dict:
    model, card, weights = shipped_model()
    cfg = model.cfg
    calls = 100 if ctx.quick else 1000
    rng = np.random.default_rng(0)
    ahead = rng.normal(0, 0.1, (64, LOOKAHEAD_BINS, 2)).astype(np.float32)

    single = TransformerEncoder(model, card)
    single.reset(1)
    rngs = [np.random.default_rng(1)]
    streaming = per_call_ms(lambda: single.step(ahead[:1], rngs), calls)

    counts = torch.zeros(1, ORIGINAL_CONTEXT, cfg.n_units)
    window = torch.as_tensor(np.repeat(ahead[:1, None], ORIGINAL_CONTEXT, axis=1))

    def full_context():
        with torch.inference_mode():
            model(counts, window)[:, -1]

    full = per_call_ms(full_context, max(10, calls // 10))

    batched = TransformerEncoder(model, card)
    batched.reset(64)
    rngs64 = [np.random.default_rng(i) for i in range(64)]
    batch_ms = per_call_ms(lambda: batched.step(ahead, rngs64), max(20, calls // 5))

    result = {
        "model": f"d_model {cfg.d_model}, {cfg.n_layers} layers, {cfg.n_heads} heads, "
        f"window {cfg.context} bins ({weights})",
        "threads": 1,
        "streaming_ms_per_bin": streaming,
        "full_context_ms_per_bin": full,
        "speedup_vs_full_context": full / streaming,
        "batched_64_ms_per_step": batch_ms,
        "batched_64_ms_per_stream": batch_ms / 64,
        "streaming_bins_per_s_vs_anchor": 1e3 / streaming / ctx.anchor_steps_per_s,
        "batched_64_stream_bins_per_s_vs_anchor": 64e3 / batch_ms / ctx.anchor_steps_per_s,
    }
    onnx_file = model_path("onnx") / "encoder.onnx"
    if onnx_file.is_file():
        result["onnxruntime_ms_per_bin"] = _onnxruntime_ms(onnx_file, cfg, ahead[:1], calls)
    return result


def _onnxruntime_ms(path, cfg, ahead, calls: int) -> float:
    import json

    import onnxruntime

    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    meta = json.loads((path.parent / "encoder.json").read_text())
    feeds = {
        "counts": np.zeros((1, cfg.n_units), np.float32),
        "lookahead": ahead,
        "state": np.zeros(meta["state_shape"], np.float32),
    }

    def step():
        _, feeds["state"] = session.run(None, feeds)

    return per_call_ms(step, calls)

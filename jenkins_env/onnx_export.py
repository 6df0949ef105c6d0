"""The streaming encoder step and the MLP decoder as ONNX graphs (``jenkins export-onnx``).

The files follow the browser contract in ``docs/architecture.md``:

* ``encoder.onnx``: ``counts`` [B, U] (previous bin), ``lookahead`` [B, 40, 2] (raw hand m/s),
  ``state`` [B, S] -> ``logits`` [B, U, 9], ``next_state`` [B, S]. The state packs every
  layer's sliding-window keys and values and the slot-validity mask; it starts as zeros
  and is fed back unchanged.
* ``decoder.onnx``: ``window`` [B, W, U] raw counts, oldest first (W = ``window_bins`` of the
  decoder, in ``decoder.json``) -> ``velocity`` [B, 2] m/s.

Each graph is run with onnxruntime on random inputs (the encoder over chained steps) and
must match torch / numpy to 1e-4, or the export fails.
"""

from __future__ import annotations

import json
import logging
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from jenkins_env.constants import BIN_S, COUNT_CLASSES, LOOKAHEAD_BINS
from jenkins_env.encoders.model import SpikeTransformer, empty_cache
from jenkins_env.errors import JenkinsError

TOLERANCE = 1e-4
OPSET = 18


def state_size(model: SpikeTransformer) -> int:
    """Floats per stream in the packed state: keys and values of every layer, then the mask."""
    cfg = model.cfg
    return 2 * cfg.n_layers * cfg.d_model * cfg.context + cfg.context


class EncoderStep(nn.Module):
    """One streaming step on a packed ``state`` [B, S] (the graph that is exported)."""

    def __init__(self, model: SpikeTransformer):
        super().__init__()
        self.model = model.eval()
        cfg = model.cfg
        self.cache_shape = (cfg.n_layers, cfg.n_heads, cfg.context, cfg.d_model // cfg.n_heads)
        self.cache_size = cfg.n_layers * cfg.d_model * cfg.context

    def forward(self, counts, lookahead, state):
        b = state.shape[0]
        n = self.cache_size
        keys = state[:, :n].reshape(b, *self.cache_shape).transpose(0, 1)
        values = state[:, n : 2 * n].reshape(b, *self.cache_shape).transpose(0, 1)
        valid = state[:, 2 * n :]
        logits, keys, values, valid = self.model.step(counts, lookahead, keys, values, valid)
        packed = [keys.transpose(0, 1).reshape(b, n), values.transpose(0, 1).reshape(b, n), valid]
        return logits, torch.cat(packed, dim=1)


def _export(module: nn.Module, args: tuple, path: Path, inputs, outputs) -> None:
    """torch.onnx (dynamo) export with a dynamic batch axis on every input and output."""
    batch = torch.export.Dim("B", min=1, max=4096)
    logging.getLogger("torch.onnx").setLevel(logging.ERROR)  # e.g. "torchvision is not installed"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        program = torch.onnx.export(
            module,
            args,
            input_names=list(inputs),
            output_names=list(outputs),
            dynamic_shapes={name: {0: batch} for name in inputs},
            opset_version=OPSET,
            dynamo=True,
            verbose=False,
        )
    program.save(str(path))
    _strip_machine_metadata(path)


def _strip_machine_metadata(path: Path) -> None:
    """Drop the exporter's per-node stack traces, which hold this machine's file paths."""
    import onnx

    model = onnx.load(str(path))
    graphs = [model.graph, *(function for function in model.functions)]
    for graph in graphs:
        for node in graph.node:
            node.doc_string = ""
            del node.metadata_props[:]
    onnx.save(model, str(path))


def _session(path: Path):
    import onnxruntime

    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1
    options.log_severity_level = 3
    return onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def export_encoder(model: SpikeTransformer, out: Path, card: dict, steps: int = 8) -> dict:
    """Write ``encoder.onnx`` / ``encoder.json`` and check them over ``steps`` chained steps."""
    from jenkins_env.reach_plane import HAND_TO_ROBOT

    model = model.eval()
    step = EncoderStep(model)
    u, size = model.cfg.n_units, state_size(model)
    example = (torch.zeros(2, u), torch.zeros(2, LOOKAHEAD_BINS, 2), torch.zeros(2, size))
    path = out / "encoder.onnx"
    _export(step, example, path, ("counts", "lookahead", "state"), ("logits", "next_state"))
    meta = {
        "n_units": u,
        "lookahead_bins": LOOKAHEAD_BINS,
        "bin_s": card.get("bin_s", BIN_S),
        "count_classes": COUNT_CLASSES,
        "state_shape": [1, size],
        "hand_to_robot": HAND_TO_ROBOT,
        "temperature": card.get("temperature", 1.0),
        "context_bins": model.cfg.context,
    }
    (out / "encoder.json").write_text(json.dumps(meta, indent=2) + "\n")
    return {
        "path": str(path),
        "state_size": size,
        "max_abs_error": check_encoder(model, path, steps),
    }


def check_encoder(model: SpikeTransformer, path: Path, steps: int, n_streams: int = 3) -> float:
    """Largest |onnxruntime - torch| of the logits over chained steps of random inputs."""
    session = _session(path)
    rng = np.random.default_rng(0)
    cache = empty_cache(model.cfg, n_streams)
    state = np.zeros((n_streams, state_size(model)), dtype=np.float32)
    worst = 0.0
    for _ in range(steps):
        counts = rng.poisson(1.0, (n_streams, model.cfg.n_units)).astype(np.float32)
        ahead = rng.normal(0.0, 0.15, (n_streams, LOOKAHEAD_BINS, 2)).astype(np.float32)
        logits, state = session.run(None, {"counts": counts, "lookahead": ahead, "state": state})
        with torch.no_grad():
            expected, *cache = model.step(torch.from_numpy(counts), torch.from_numpy(ahead), *cache)
        worst = max(worst, float(np.abs(logits - expected.numpy()).max()))
    if worst > TOLERANCE:
        raise JenkinsError(f"encoder.onnx differs from torch by {worst:.2e} (> {TOLERANCE})")
    return worst


def export_decoder(decoder, out: Path) -> dict:
    """Write ``decoder.onnx`` / ``decoder.json`` for an ``MLPDecoder`` and check them."""
    module = decoder.torch_module().eval()
    u = decoder.n_units
    path = out / "decoder.onnx"
    example = (torch.zeros(2, decoder.window_bins, u),)
    _export(module, example, path, ("window",), ("velocity",))
    meta = {"n_units": u, "window_bins": decoder.window_bins, "bin_s": BIN_S}
    (out / "decoder.json").write_text(json.dumps(meta, indent=2) + "\n")
    return {"path": str(path), "max_abs_error": check_decoder(decoder, path)}


def check_decoder(decoder, path: Path, n_windows: int = 4) -> float:
    """Largest |onnxruntime - numpy decoder| on random windows (last bin of each window)."""
    session = _session(path)
    rng = np.random.default_rng(1)
    shape = (n_windows, decoder.window_bins, decoder.n_units)
    windows = rng.poisson(0.3, shape).astype(np.float32)
    (got,) = session.run(None, {"window": windows})
    expected = np.stack([decoder.predict(w, [0, len(w)])[-1] for w in windows])
    worst = float(np.abs(got - expected).max())
    if worst > TOLERANCE:
        raise JenkinsError(
            f"decoder.onnx differs from the numpy decoder by {worst:.2e} (> {TOLERANCE})"
        )
    return worst


def export_pair(encoder, decoder, out: Path) -> dict:
    """Export the transformer ``encoder`` and the MLP ``decoder`` (names or folders) into ``out``.

    Refuses any other kind of model, and a pair whose unit counts differ.
    """
    from jenkins_env.decoders import MLPDecoder, load_decoder
    from jenkins_env.encoders import TransformerEncoder, load_encoder

    name = encoder
    encoder = load_encoder(name)
    if not isinstance(encoder, TransformerEncoder):
        raise JenkinsError(
            f"{name!r} is an {encoder.card['kind']} model; only the transformer "
            "exports (the shipped one is `transformer`; train another with `jenkins train encoder`)"
        )
    name = decoder
    decoder = load_decoder(name)
    if not isinstance(decoder, MLPDecoder):
        raise JenkinsError(f"{name} is not an MLP decoder; only the MLP exports")
    if decoder.n_units != encoder.n_units:
        raise JenkinsError(
            f"the encoder has {encoder.n_units} units but the decoder {decoder.n_units}; "
            "export a matching pair"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return {
        "out": str(out),
        "encoder": export_encoder(encoder.model, out, encoder.card),
        "decoder": export_decoder(decoder, out),
        "tolerance": TOLERANCE,
    }

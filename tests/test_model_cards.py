"""Model cards name their data by fingerprint and a portable path, never a machine's own."""

import json
import re
from types import SimpleNamespace

from jenkins_env.resources import model_path
from jenkins_env.train.encoder import data_card

SESSION = SimpleNamespace(fingerprint="ab" * 32, n_trials=3, n_bins=120)
MACHINE_PATH = re.compile(r"(^|[\s'\"(=])(~?/[\w.-]+/|[A-Za-z]:[\\/])")
"""An absolute POSIX path of two levels or more, a home-relative one, or a Windows drive."""


def _strings(value):
    if isinstance(value, dict):
        for item in value.values():
            yield from _strings(item)
    elif isinstance(value, list):
        for item in value:
            yield from _strings(item)
    elif isinstance(value, str):
        yield value


def test_shipped_cards_hold_no_absolute_path():
    cards = sorted(model_path("").rglob("*.json"))
    assert len(cards) >= 6, cards
    for card in cards:
        for text in _strings(json.loads(card.read_text())):
            assert not MACHINE_PATH.search(text), f"{card}: {text!r}"


def test_the_machine_path_pattern_finds_paths_only():
    for text in ("/root/.cache/x.nwb", "see ~/data/s.nwb", "C:\\Users\\me", "path=/home/a/b"):
        assert MACHINE_PATH.search(text), text
    for text in ("(v - mean) / std", "models/encoder", "jenkins train encoder --out models/x"):
        assert not MACHINE_PATH.search(text), text


def test_data_card_is_relative_to_the_cache_or_names_the_file_only(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("JENKINS_ENV_CACHE", str(cache))
    inside = cache / "dandi" / "sub-Jenkins.nwb"
    card = data_card(SESSION, inside)
    assert card == {
        "relative_to": "cache",
        "path": "dandi/sub-Jenkins.nwb",
        "fingerprint": SESSION.fingerprint,
        "n_trials": 3,
        "n_bins": 120,
    }
    elsewhere = data_card(SESSION, tmp_path / "mine" / "session.nwb")
    assert (elsewhere["relative_to"], elsewhere["path"]) == (None, "session.nwb")


def test_shipped_encoder_cards_point_into_the_cache():
    for name in ("encoder", "encoder_analytic"):
        data = json.loads((model_path(name) / "card.json").read_text())["data"]
        assert data["relative_to"] == "cache" and data["path"].endswith(".nwb"), name
        assert len(data["fingerprint"]) == 64, name


def test_shipped_onnx_files_hold_no_machine_path():
    import onnx

    files = sorted(model_path("onnx").glob("*.onnx"))
    assert files
    for path in files:
        model = onnx.load(str(path))
        for node in model.graph.node:
            texts = [node.doc_string, *(prop.value for prop in node.metadata_props)]
            assert not any(MACHINE_PATH.search(text) for text in texts), (path.name, node.name)


def test_train_encoder_defaults_are_the_shipped_recipe():
    """``jenkins train encoder`` with no flags reproduces the shipped transformer's settings."""
    from dataclasses import fields

    from jenkins_env.train.encoder import TrainConfig

    training = json.loads(model_path("encoder/card.json").read_text())["training"]
    defaults = TrainConfig()
    for field in fields(TrainConfig):
        if field.name in training:
            assert getattr(defaults, field.name) == training[field.name], field.name


def test_train_decoder_defaults_are_the_shipped_mlp_recipe():
    """``jenkins train decoder`` with no flags reproduces the shipped MLP's settings, its
    teacher being the GRU fitted in the same run (``--out models/decoder``: models/decoder/gru)."""
    from jenkins_env.commands.train_decoder import MLP_OPTIONS, build_parser

    card = json.loads(model_path("decoder/mlp/card.json").read_text())
    training = card["training"]
    defaults = build_parser("jenkins train decoder").parse_args([])
    for name, _, _ in MLP_OPTIONS:
        assert getattr(defaults, name) == training[name], name
    assert defaults.teacher == "gru" and training["teacher"] == "models/decoder/gru"
    assert "--out models/decoder" in card["command"]
    assert (defaults.lr_schedule == "cosine") == training["cosine_lr"]

"""`jenkins train ppo`: a short run beats the random policy on the held-out episodes."""

import json
import tempfile

import pytest

from jenkins_env.commands import train_ppo as ppo


@pytest.mark.slow
def test_short_ppo_run_beats_random(tmp_path, capsys, monkeypatch):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    argv = ["--timesteps", "1024", "--n-envs", "1", "--eval-episodes", "2", "--obs-window", "2"]
    out = tmp_path / "ppo"
    assert ppo.main([*argv, "--out", str(out), "--json"], prog="jenkins train ppo") == 0
    assert not list(scratch.glob("SB3-*"))  # no empty stable-baselines3 log folder left behind
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["beats_random"] and result["ppo"]["mean_return"] > result["random"]["mean_return"]
    assert (out / "model.zip").is_file()
    card = json.loads((out / "card.json").read_text())
    assert card["timesteps"] == 1024 and card["env"]["id"] == "JenkinsReach-v0"


def test_bad_arguments_fail_cleanly(capsys):
    assert ppo.main(["--timesteps", "0", "--json"], prog="jenkins train ppo") == 1
    assert "timesteps" in json.loads(capsys.readouterr().out.strip().splitlines()[-1])["error"]

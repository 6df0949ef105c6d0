"""`jenkins train ppo`: a short run beats the random policy on the held-out episodes."""

import json

import pytest

from jenkins_env.commands import train_ppo as ppo


@pytest.mark.slow
def test_short_ppo_run_beats_random(tmp_path, capsys):
    argv = ["--timesteps", "1024", "--n-envs", "1", "--eval-episodes", "2", "--obs-window", "2"]
    assert ppo.main([*argv, "--out", str(tmp_path), "--json"], prog="jenkins train ppo") == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["beats_random"] and result["ppo"]["mean_return"] > result["random"]["mean_return"]
    assert (tmp_path / "model.zip").is_file()
    card = json.loads((tmp_path / "card.json").read_text())
    assert card["timesteps"] == 1024 and card["env"]["id"] == "JenkinsReach-v0"


def test_bad_arguments_fail_cleanly(capsys):
    assert ppo.main(["--timesteps", "0", "--json"], prog="jenkins train ppo") == 1
    assert "timesteps" in json.loads(capsys.readouterr().out.strip().splitlines()[-1])["error"]

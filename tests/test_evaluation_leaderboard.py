"""The leaderboard's table and reach plot from hand-made summaries and traces."""

import math

import numpy as np

from jenkins_env.evaluation.leaderboard import markdown_table, plot_reaches, regenerate_command
from jenkins_env.evaluation.nwb_export import EpisodeTrace
from jenkins_env.evaluation.suite import get_suite


def test_table_has_a_row_per_decoder_and_says_why_one_is_missing():
    rows = [
        (
            "oracle",
            {"center-out": {"success_rate": 1.0, "itr_bits_per_s": 3.571, "dial_in_time_s": 0.0}},
        ),
        (
            "random",
            {
                "center-out": {
                    "success_rate": 0.0,
                    "itr_bits_per_s": 0.0,
                    "dial_in_time_s": math.nan,
                    "failed_episodes": 2.0,
                }
            },
        ),
        ("ppo", "no stable-baselines3 model at models/ppo/model.zip"),
    ]
    table = markdown_table(rows, ["center-out"])
    lines = table.splitlines()
    assert lines[2] == "| decoder | success | ITR (bits/s) | dial-in (s) |"
    assert "| oracle | 100% | 3.57 | 0.00 |" in lines
    assert "| random (2 failed episodes) | 0% | 0.00 | – |" in lines
    assert "| ppo | not available: no stable-baselines3 model at models/ppo/model.zip |" in lines


def test_reach_plot_is_written(tmp_path):
    steps = 30
    path = np.linspace([0, 0], [0.1, 0.0], steps)
    trace = EpisodeTrace(
        "center-out",
        0,
        0,
        np.zeros((steps, 3), int),
        np.zeros((steps, 2)),
        np.zeros((steps, 2)),
        path,
        path,
        path,
        np.tile([0.1, 0.0], (steps, 1)),
        5,
        10,
        15,
        25,
        True,
    )
    figure = tmp_path / "reaches.png"
    plot_reaches([trace], get_suite("reach-v4").tasks[0], "oracle", figure, 0.02)
    assert figure.stat().st_size > 5000


def test_the_regenerate_line_turns_a_variant_back_into_its_flags():
    variant = get_suite("full-v4").with_env_kwargs(encoder="generator")
    assert regenerate_command(variant.name, "docs/lb") == (
        "OMP_NUM_THREADS=1 jenkins eval env --leaderboard --suite full-v4 --encoder generator "
        "--out docs/lb"
    )
    assert regenerate_command("quick-v4", "lb", 4).endswith(
        "--suite quick-v4 --out lb --episodes 4"
    )

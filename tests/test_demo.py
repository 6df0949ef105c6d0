"""`jenkins demo`: writes metrics.json, the .rrd recording and the PNG figure."""

import json

import numpy as np

from jenkins_env.commands import demo


def _run(argv, capsys):
    code = demo.main([*argv, "--encoder", "analytic", "--json"], prog="jenkins demo")
    return code, json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_demo_writes_metrics_recording_and_figure(tmp_path, capsys):
    code, result = _run(["--out", str(tmp_path), "--seconds", "2"], capsys)
    assert code == 0, result
    for name in ("metrics.json", "demo.rrd", "demo.png"):
        assert (tmp_path / name).stat().st_size > 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics["segments"]) == {"center-out", "circle"}
    for key in (
        "velocity_r2_vs_leader",
        "velocity_gain_vs_leader",
        "velocity_r2_vs_intended",
        "follower_path_rmse_m",
        "success_rate",
    ):
        assert np.isfinite(metrics[key]), key
    assert metrics["seconds"] == 8 * 2.0 + 2.0 and 0 <= metrics["follower_path_rmse_m"] < 0.05
    moving, resting = (metrics[f"follower_path_rmse_{part}_m"] for part in ("moving", "resting"))
    assert min(moving, resting) <= metrics["follower_path_rmse_m"] <= max(moving, resting)
    assert (tmp_path / "demo.png").read_bytes()[:4] == b"\x89PNG"


def test_demo_follows_a_csv_path_and_rejects_bad_files(tmp_path, capsys):
    t = np.linspace(0, 1.0, 51)
    rows = np.column_stack([t, 0.05 * np.sin(2 * np.pi * t), 0.05 * np.cos(2 * np.pi * t) - 0.05])
    path = tmp_path / "path.csv"
    np.savetxt(path, rows, delimiter=",", header="t,x,y", comments="")
    code, result = _run(["--out", str(tmp_path / "out"), "--trajectory", str(path)], capsys)
    assert code == 0 and list(result["segments"]) == ["path"]
    assert result["seconds"] == 2.0  # a 1 s lead-in from the centre, then the path

    (tmp_path / "cm.csv").write_text("0,0,0\n1,5,5\n")
    code, result = _run(
        ["--out", str(tmp_path / "bad"), "--trajectory", str(tmp_path / "cm.csv")], capsys
    )
    assert code == 1 and "metres, not centimetres" in result["error"]
    code, result = _run(["--trajectory", "spiral"], capsys)
    assert code == 1 and "center-out, circle, all, random:N, reaches:N or a CSV" in result["error"]


def test_demo_repeats_report_the_spread_over_fresh_seeds(tmp_path, capsys):
    code, result = _run(
        ["--out", str(tmp_path), "--trajectory", "circle", "--seconds", "3", "--repeats", "3"],
        capsys,
    )
    assert code == 0, result
    repeats = result["repeats"]
    assert repeats["n"] == 3 and repeats["first_seeds"] == [0, 1, 2]  # one path: a seed a run
    r2 = repeats["segments"]["circle"]["velocity_r2_vs_leader"]
    assert r2["values"][0] == result["velocity_r2_vs_leader"]  # the figure's run comes first
    assert len(set(r2["values"])) == 3  # every run on spikes of its own
    assert r2["mean"] == np.mean(r2["values"]) and r2["sd"] > 0
    assert repeats["velocity_r2_vs_leader"]["values"] == r2["values"]  # one segment: the same

    code, result = _run(["--out", str(tmp_path / "bad"), "--repeats", "0"], capsys)
    assert code == 1 and "--repeats" in result["error"]


def test_random_paths_are_smooth_reaches_drawn_from_their_seed(tmp_path, capsys):
    from jenkins_env.demo import RANDOM_PATH, random_path

    t = np.arange(0, RANDOM_PATH["duration_s"], 0.02)
    paths = [random_path(seed)(t) for seed in (0, 1, 0)]
    np.testing.assert_array_equal(paths[0], paths[2])
    assert not np.allclose(paths[0], paths[1])
    low, high = RANDOM_PATH["peak_speed_m_s"]
    for points in paths[:2]:
        np.testing.assert_allclose(points[0], 0.0, atol=1e-12)  # from the centre
        assert np.abs(points).max() <= RANDOM_PATH["extent_m"] + 1e-9
        peak = np.linalg.norm(np.diff(points, axis=0), axis=1).max() / 0.02
        assert 0.5 * low < peak <= high + 0.01

    code, result = _run(
        ["--out", str(tmp_path), "--trajectory", "random:3", "--seconds", "2"], capsys
    )
    assert code == 0 and list(result["segments"]) == ["random:3"] and result["seconds"] == 2.0
    code, result = _run(["--out", str(tmp_path / "bad"), "--trajectory", "random:x"], capsys)
    assert code == 1 and "random:N with N a non-negative integer" in result["error"]

"""The synthetic generator: NWB validity, determinism, statistics in the ranges Jenkins shows."""

import json

import numpy as np
import pynwb
import pytest

from jenkins_env.commands.data import main
from jenkins_env.data import default_session_path, read_session, split_session, synthesize_session
from jenkins_env.data import synth_nwb as data_writer
from jenkins_env.data.decodability import ridge_decodability
from jenkins_env.data.session import MOVEMENT_KINDS
from jenkins_env.data.stats import EPOCHS, REAL_MOVE_EPOCH, epoch_session, session_stats
from jenkins_env.data.synth import GENERATOR_VERSION


@pytest.fixture(scope="module")
def medium(tmp_path_factory):
    path = tmp_path_factory.mktemp("synth") / "medium.nwb"
    synthesize_session(path, n_trials=320, n_units=96, seed=3)
    return read_session(path)


@pytest.fixture(scope="module")
def medium_stats(medium):
    return session_stats(medium)


def test_valid_nwb_in_the_000070_layout(tiny_nwb):
    assert pynwb.validate(path=str(tiny_nwb)) == []
    with pynwb.NWBHDF5IO(str(tiny_nwb), mode="r") as io:
        nwb = io.read()
        for column in ("x", "y", "z", "imp", "location", "filtering", "group", "group_name"):
            assert column in nwb.electrodes.colnames
        assert set(nwb.electrodes["location"][:]) == {"M1", "PMd"}
        for column in ("electrodes", "electrode_group", "obs_intervals"):
            assert column in nwb.units.colnames
        for column in (
            "discard_trial task_success target_presentation_time go_cue_time move_begins_time "
            "move_ends_time reaction_time target_positions hit_target_position maze_condition "
            "maze_num_targets maze_num_barriers trial_type trial_version correct_reach "
            "novel_maze proto_trial barrier_info target_size"
        ).split():
            assert column in nwb.trials.colnames, column
        series = nwb.processing["behavior"]["Position"].spatial_series
        assert {"Hand", "Cursor", "Eye"} <= set(series)
        assert series["Hand"].conversion == pytest.approx(0.001)


def test_same_seed_same_fingerprint(tmp_path, tiny_nwb):
    again = synthesize_session(tmp_path / "again.nwb", n_trials=40, n_units=24, seed=0)
    other = synthesize_session(tmp_path / "other.nwb", n_trials=40, n_units=24, seed=1)
    reference = read_session(tiny_nwb).fingerprint
    assert read_session(again).fingerprint == reference
    assert read_session(other).fingerprint != reference


def test_whole_session_statistics(medium_stats):
    s = medium_stats
    assert 1.5 < s["mean_rate_hz"] < 5.0
    assert 0.8 < s["rate_percentiles_hz"]["p50"] < 3.0
    assert 0.2 < s["fraction_units_under_1hz"] < 0.5
    assert s["fraction_empty_bins"] > 0.85
    assert 1.05 < s["fano_factor_hold"] < 1.5
    assert 0.9 < s["fano_factor_movement"] < s["fano_factor_hold"]
    assert 0.06 <= s["neural_lead_s"] <= 0.12
    assert 0.2 < s["reaction_time_s"] < 0.5
    profile = np.array(s["speed_profile_m_s"]["mean_speed"])
    onset = -s["speed_profile_m_s"]["first_bin_from_move_onset"]
    assert profile[:onset].max() < 0.02 and profile.max() > 0.4  # still before onset, then a bell
    assert 3 <= int(np.argmax(profile)) - onset <= 12


def test_move_epoch_is_anchored_to_real_jenkins(medium):
    epoch = epoch_session(medium, EPOCHS["move"])
    assert np.all(np.diff(epoch.trial_starts) == 35)  # bins centred in -250..+450 ms
    assert np.all(epoch.trials.move_onset_bin == 13)
    assert set(epoch.trials.kind) == {"centre_out"}
    s = session_stats(epoch)
    real = REAL_MOVE_EPOCH
    for name, value in real["rate_percentiles_hz"].items():
        assert 0.75 * value < s["rate_percentiles_hz"][name] < 1.33 * value, name
    assert abs(s["fraction_units_under_1hz"] - real["fraction_units_under_1hz"]) < 0.06
    assert 0.8 * real["peak_speed_m_s"] < s["peak_speed_m_s"] < 1.1 * real["peak_speed_m_s"]
    assert abs(s["reach_distance_m"] - real["reach_distance_m"]) < 0.01
    assert 0.06 <= s["neural_lead_s"] <= 0.1


def test_decodability_report_scores_each_kind(medium):
    report = ridge_decodability(medium)
    test = split_session(medium)["test"]
    assert set(report["test_r2_by_kind"]) == set(MOVEMENT_KINDS)
    assert sum(report["test_trials_by_kind"].values()) == test.n_trials
    # A small session (96 units, 250 training trials) is decodable, though less than real data.
    assert 0.3 < report["test_r2_by_kind"]["centre_out"] < report["real_jenkins_r2_wiener_filter"]


def test_default_session_decodes_like_real_jenkins_not_easier():
    """Issue 13's realism bound on the embedded default: the project's ridge on its held-out
    centre-out trials scores at least 0.70 and no more than a Wiener filter on real Jenkins."""
    report = ridge_decodability(read_session(default_session_path(progress=False)))
    centre_out = report["test_r2_by_kind"]["centre_out"]
    assert 0.70 <= centre_out <= report["real_jenkins_r2_wiener_filter"], centre_out


def test_every_split_holds_every_kind(medium):
    for name, part in split_session(medium).items():
        assert set(part.trials.kind) == set(MOVEMENT_KINDS), name


def test_continuous_movement_stays_in_the_workspace_at_its_speeds(medium):
    speed = np.linalg.norm(medium.velocity, axis=1)
    for kind, (low, high) in {
        "pursuit": (0.12, 0.8),
        "circle": (0.04, 0.7),
        "figure_eight": (0.04, 0.9),
        "drift": (0.02, 0.25),
    }.items():
        trials = np.flatnonzero(medium.trials.kind == kind)
        peaks = [speed[medium.trial_slice(k)].max() for k in trials]
        assert low < min(peaks) and max(peaks) < high, kind
    continuous = medium.select(np.flatnonzero(medium.trials.kind != "centre_out"))
    assert np.abs(continuous.position).max() < 0.141
    holds = medium.select(np.flatnonzero(medium.trials.kind == "hold"))
    last = holds.position[holds.trial_starts[1:] - 1]
    assert np.all(np.linalg.norm(last, axis=1) > 0.035)  # the hold is away from the centre


def test_bad_config_is_refused(tmp_path):
    with pytest.raises(ValueError, match="n_units"):
        synthesize_session(tmp_path / "x.nwb", n_trials=5, n_units=0, seed=0)


def test_default_session_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("JENKINS_ENV_CACHE", str(tmp_path))
    monkeypatch.setattr(data_writer, "DEFAULT_TRIALS", 12)
    monkeypatch.setattr(data_writer, "DEFAULT_UNITS", 6)
    path = default_session_path(progress=False)
    assert path.parent == tmp_path and f"v{GENERATOR_VERSION}_seed0" in path.name
    written = path.stat().st_mtime_ns
    assert default_session_path(progress=False) == path and path.stat().st_mtime_ns == written
    assert read_session(path).n_units == 6
    assert not list(tmp_path.glob("*.partial.nwb"))


def last_json(capsys) -> dict:
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_cli_synth_info_fetch(tmp_path, capsys, monkeypatch):
    out = tmp_path / "cli.nwb"
    assert (
        main(
            ["synth", "--out", str(out), "--trials", "20", "--units", "8", "--seed", "2", "--json"],
            "jenkins data",
        )
        == 0
    )
    assert last_json(capsys)["n_units"] == 8
    assert main(["info", str(out), "--json"], "jenkins data") == 0
    info = last_json(capsys)
    assert info["n_units"] == 8 and info["n_trials"] == 20
    assert 0 < info["n_valid_trials"] <= 20 and info["n_bins"] > 20 * 50
    for key in (
        "duration_s",
        "mean_rate_hz",
        "fano_factor_hold",
        "fraction_empty_bins",
        "peak_speed_m_s",
    ):
        assert key in info
    assert sum(info["trial_kinds"].values()) == 20
    assert main(["info", str(out), "--epoch", "move", "--json"], "jenkins data") == 0
    moving = last_json(capsys)
    assert moving["epoch_window_ms"] == [-250, 450]
    assert moving["epoch_trials"] == info["valid_trial_kinds"]["centre_out"]
    assert moving["n_bins"] == info["n_bins"]  # the whole session's, next to the epoch's
    assert "reaction_time_s" not in moving and "rate_percentiles_hz" in moving
    assert moving["real_jenkins"]["peak_speed_m_s"] == 0.87
    assert main(["info", str(tmp_path / "missing.nwb"), "--json"], "jenkins data") == 1
    assert "no such file" in last_json(capsys)["error"]
    monkeypatch.setitem(__import__("sys").modules, "dandi.download", None)
    assert main(["fetch", "--json"], "jenkins data") != 0
    assert "dandi" in last_json(capsys)["error"]

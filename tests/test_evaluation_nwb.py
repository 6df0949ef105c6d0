"""Episodes written as NWB read back exactly through the project's own reader."""

import numpy as np
import pytest

from jenkins_env.data import read_session
from jenkins_env.evaluation.nwb_export import EpisodeTrace, write_episodes


def trace(index: int, steps: int, n_units: int, rng) -> EpisodeTrace:
    t = np.arange(steps) * 0.02
    leader = 0.08 * np.stack([np.sin(t), np.cos(t) - 1], axis=1)
    return EpisodeTrace(
        task="center-out",
        index=index,
        seed=index,
        counts=rng.poisson(0.6, (steps, n_units)).clip(0, 8),
        intended=np.gradient(leader, 0.02, axis=0),
        decoded=rng.normal(size=(steps, 2)),
        leader=leader,
        follower=leader + 0.001,
        cursor=leader,
        target=np.tile([0.08, 0.0], (steps, 1)),
        target_on_step=10,
        go_step=25,
        move_step=35,
        acquired_step=50 if index != 1 else None,
        success=index != 1,
        leader_world=rng.normal(size=(steps, 3)),
        follower_world=rng.normal(size=(steps, 3)),
    )


def test_round_trip_gives_back_counts_paths_and_trials(tmp_path):
    rng = np.random.default_rng(0)
    traces = [trace(k, 60 + 7 * k, 12, rng) for k in range(3)]
    path = write_episodes(tmp_path / "episodes.nwb", traces, n_units=12)

    every = read_session(path, valid_only=False)
    np.testing.assert_array_equal(every.counts, np.concatenate([t.counts for t in traces]))
    np.testing.assert_array_equal(np.diff(every.trial_starts), [60, 67, 74])
    np.testing.assert_allclose(
        every.position, np.concatenate([t.leader for t in traces]), atol=1e-6
    )
    np.testing.assert_array_equal(every.trials.target_on_bin, [10, 10, 10])
    np.testing.assert_array_equal(every.trials.go_cue_bin, [25, 25, 25])
    np.testing.assert_array_equal(every.trials.move_onset_bin, [35, 35, 35])
    np.testing.assert_allclose(every.trials.target, [[0.08, 0.0]] * 3)

    valid = read_session(path)  # the failed episode is task_success == 0
    assert valid.n_trials == 2 and list(valid.trials.index) == [0, 2]


def test_the_file_is_valid_nwb_with_the_closed_loop_series(tmp_path):
    from pynwb import NWBHDF5IO, validate

    rng = np.random.default_rng(1)
    traces = [trace(0, 40, 6, rng)]
    path = write_episodes(
        tmp_path / "one.nwb", traces, n_units=6, encoder="analytic", decoder="oracle"
    )
    assert validate(path=str(path)) == []
    with NWBHDF5IO(str(path), "r") as io:
        nwb = io.read()
        assert nwb.identifier.startswith("jenkins-env-closed-loop-")
        assert nwb.session_description.startswith("jenkins-env closed-loop episodes")
        assert "encoder analytic" in nwb.session_description
        assert "decoder oracle" in nwb.session_description
        assert "synth" not in nwb.identifier + nwb.session_description + nwb.units.description
        assert set(nwb.processing["behavior"]["Position"].spatial_series) == {"Hand", "Cursor"}
        loop = nwb.processing["closed_loop"]
        np.testing.assert_allclose(loop["decoded_velocity"].data[:], traces[0].decoded)
        np.testing.assert_allclose(loop["follower_ee_world"].data[:], traces[0].follower_world)
        cursor = nwb.processing["behavior"]["Position"]["Cursor"]
        np.testing.assert_allclose(
            cursor.data[:] * cursor.conversion, traces[0].follower, atol=1e-6
        )


def test_bad_input_is_refused(tmp_path):
    rng = np.random.default_rng(2)
    with pytest.raises(ValueError, match="no episodes"):
        write_episodes(tmp_path / "x.nwb", [], n_units=4)
    with pytest.raises(ValueError, match=r"expected \(T, 5\)"):
        write_episodes(tmp_path / "x.nwb", [trace(0, 30, 4, rng)], n_units=5)

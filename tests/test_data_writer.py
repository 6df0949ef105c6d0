"""The general NWB writer: any session in the 000070 layout, read back by the project's reader."""

import numpy as np
import pytest

from jenkins_env.data import read_session, write_session
from jenkins_env.data.writer import Series, millimetres


def session(**overrides) -> dict:
    """Two trials of 1 s (50 bins each), 3 units, a still hand at (1 cm, 0), one extra series."""
    timestamps = np.arange(0.0, 2.2, 0.01)
    hand = np.tile([0.01, 0.0], (len(timestamps), 1))
    spikes = [np.array([0.005, 0.51, 1.05]), np.array([]), np.array([1.21])]
    fields = dict(
        identifier="test-session",
        session_description="a hand-made session",
        spike_times=np.concatenate(spikes),
        spike_index=np.cumsum([len(s) for s in spikes]),
        unit_area=np.array([0, 1, 1]),
        observed_until_s=2.2,
        trials={
            "start_time": ("start (s)", np.array([0.0, 1.1])),
            "stop_time": ("stop (s)", np.array([1.0, 2.1])),
            "task_success": ("success", np.array([1, 0], dtype=np.uint8)),
            "go_cue_time": ("go cue (s)", np.array([0.2, 1.3])),
            "target_positions": (
                "targets (mm)",
                [millimetres([[0.05, 0.0]]), np.zeros((0, 2), dtype=np.int16)],
            ),
        },
        timestamps=timestamps,
        positions={"Hand": hand, "Cursor": hand},
        filtering="none",
        units_description="hand-made units",
        experimenter="tests",
        processing={"extra": ("an extra module", [Series("speed", np.zeros(len(hand)), "m/s")])},
    )
    return fields | overrides


def test_a_general_session_round_trips_and_validates(tmp_path):
    from pynwb import NWBHDF5IO, validate

    path = tmp_path / "general.nwb"
    write_session(path, **session())
    assert validate(path=str(path)) == []
    every = read_session(path, valid_only=False)
    assert every.counts.shape == (100, 3)
    np.testing.assert_array_equal(every.counts.sum(axis=0), [2, 0, 1])  # 1.05 s is between trials
    assert every.counts[0, 0] == every.counts[25, 0] == every.counts[55, 2] == 1
    np.testing.assert_allclose(every.position, 0.01 * np.eye(2)[[0] * 100], atol=1e-6)
    np.testing.assert_array_equal(every.trials.go_cue_bin, [10, 10])
    np.testing.assert_allclose(every.trials.target[0], [0.05, 0.0])
    assert read_session(path).n_trials == 1
    with NWBHDF5IO(str(path), "r") as io:
        nwb = io.read()
        assert nwb.identifier == "test-session"
        assert list(nwb.electrodes["location"][:]) == ["PMd", "M1", "M1"]
        assert np.isnan(nwb.electrodes["imp"][:]).all()
        assert nwb.processing["extra"]["speed"].timestamps[:].shape == (220,)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"unit_area": np.array([0, 1])}, "spike_index has 3 entries for 2 units"),
        ({"spike_index": np.array([3, 3, 5])}, "last equal to len"),
        ({"trials": {"start_time": ("s", np.zeros(2))}}, "no 'stop_time' column"),
        (
            {"trials": {"start_time": ("s", np.zeros(2)), "stop_time": ("s", np.ones(3))}},
            "'stop_time' has 3 rows for 2 trials",
        ),
        ({"positions": {"Cursor": np.zeros((220, 2))}}, "must start with 'Hand'"),
        ({"positions": {"Hand": np.zeros((220, 3))}}, r"expected \(220, 2\)"),
    ],
)
def test_inconsistent_sessions_are_refused(tmp_path, overrides, message):
    with pytest.raises(ValueError, match=message):
        write_session(tmp_path / "bad.nwb", **session(**overrides))

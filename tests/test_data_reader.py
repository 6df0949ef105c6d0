"""The NWB reader against independent computations on small synthetic files."""

from datetime import datetime, timezone

import numpy as np
import pytest
from pynwb import NWBHDF5IO, NWBFile
from pynwb.behavior import Position, SpatialSeries

from jenkins_env.constants import BIN_S
from jenkins_env.data import NO_EVENT, read_session, split_session
from jenkins_env.data.session import MOVEMENT_KINDS, UNKNOWN_KIND
from jenkins_env.errors import DataError


def raw_parts(path):
    """Spike times per unit, trials columns and Hand in metres, read independently."""
    with NWBHDF5IO(str(path), mode="r") as io:
        nwb = io.read()
        spikes = [np.asarray(nwb.units["spike_times"][u]) for u in range(len(nwb.units))]
        trials = {
            name: np.asarray(nwb.trials[name].data[:])
            for name in ("start_time", "stop_time", "discard_trial", "task_success")
        }
        hand = nwb.processing["behavior"]["Position"]["Hand"]
        position = np.asarray(hand.data[:], dtype=float) * hand.conversion
        timestamps = np.asarray(hand.timestamps[:])
    return spikes, trials, position, timestamps


def test_counts_match_an_independent_histogram(tiny_nwb):
    session = read_session(tiny_nwb, valid_only=False)
    spikes, trials, _, _ = raw_parts(tiny_nwb)
    assert session.n_units == len(spikes) == 24
    assert session.n_trials == len(trials["start_time"])
    assert session.counts.dtype == np.int64
    for k in range(session.n_trials):
        start, stop = trials["start_time"][k], trials["stop_time"][k]
        n = int(np.floor((stop - start) / BIN_S + 1e-9))  # trials may last whole bins
        edges = start + np.arange(n + 1) * BIN_S
        expected = np.stack([np.histogram(s, bins=edges)[0] for s in spikes], axis=1)
        np.testing.assert_array_equal(session.counts[session.trial_slice(k)], expected)
    assert session.counts.sum() > 1000


def test_velocity_is_the_bin_mean_of_finite_differences(tiny_nwb):
    session = read_session(tiny_nwb, valid_only=False)
    _, trials, position, timestamps = raw_parts(tiny_nwb)
    gradient = np.gradient(position, timestamps, axis=0)
    for k in (0, 7, 21):
        start = trials["start_time"][k]
        for j in range(0, session.trial_starts[k + 1] - session.trial_starts[k], 9):
            inside = (timestamps >= start + j * BIN_S) & (timestamps < start + (j + 1) * BIN_S)
            row = session.trial_starts[k] + j
            np.testing.assert_allclose(
                session.velocity[row], gradient[inside].mean(axis=0), atol=1e-9
            )
            np.testing.assert_allclose(
                session.position[row], position[inside].mean(axis=0), atol=1e-9
            )
    # Averaged central differences telescope to (end - start) / bin_s up to the edge samples.
    speed = np.linalg.norm(session.velocity, axis=1)
    assert 0.4 < np.percentile(speed, 99.5) < 1.2
    assert np.abs(session.position).max() < 0.2


def test_only_valid_trials_are_kept(tiny_nwb):
    _, trials, _, _ = raw_parts(tiny_nwb)
    valid = (trials["discard_trial"] == 0) & (trials["task_success"] == 1)
    assert not valid.all(), "the generator should flag some trials"
    session = read_session(tiny_nwb)
    np.testing.assert_array_equal(session.trials.index, np.flatnonzero(valid))
    assert session.trials.valid.all()
    everything = read_session(tiny_nwb, valid_only=False)
    np.testing.assert_array_equal(everything.trials.valid, valid)
    assert everything.select(np.flatnonzero(valid)).fingerprint == session.fingerprint


def test_trial_metadata_is_consistent(tiny_nwb):
    session = read_session(tiny_nwb)
    t = session.trials
    assert set(t.kind) == set(MOVEMENT_KINDS)
    maze = t.kind == "centre_out"
    length = np.diff(session.trial_starts)[maze]
    assert np.all((0 < t.target_on_bin[maze]) & (t.target_on_bin[maze] < t.go_cue_bin[maze]))
    assert np.all(t.go_cue_bin[maze] < t.move_onset_bin[maze])
    assert np.all(t.move_onset_bin[maze] < length)
    assert np.all((t.condition[maze] >= 1) & (t.condition[maze] <= 40))
    distance = np.linalg.norm(t.target[maze], axis=1)
    assert np.all((distance > 0.095) & (distance < 0.16))
    # Outside the maze there are no maze events or conditions.
    for events in (t.target_on_bin, t.go_cue_bin, t.move_onset_bin):
        assert np.all(events[~maze] == NO_EVENT)
    assert np.all(t.condition[~maze] == 0)
    final = session.position[session.trial_starts[1:] - 1]
    assert np.abs(final - t.target).max() < 0.002  # every trial ends at rest on its target


def test_select_and_split(tiny_nwb):
    session = read_session(tiny_nwb)
    picked = session.select([2, 0])
    np.testing.assert_array_equal(
        picked.counts,
        np.concatenate(
            [session.counts[session.trial_slice(2)], session.counts[session.trial_slice(0)]]
        ),
    )
    np.testing.assert_array_equal(picked.trials.index, session.trials.index[[2, 0]])
    parts = split_session(session)
    n = session.n_trials
    sizes = {name: part.n_trials for name, part in parts.items()}
    assert sizes["test"] == sizes["val"] == round(0.1 * n)
    assert sum(sizes.values()) == n
    assert parts["train"].trials.start_time.max() < parts["val"].trials.start_time.min()
    assert parts["val"].trials.start_time.max() < parts["test"].trials.start_time.min()


def new_nwb(name: str) -> NWBFile:
    """An empty hand-made NWB file."""
    return NWBFile(
        session_description=name,
        identifier=name,
        session_start_time=datetime(2020, 1, 1, tzinfo=timezone.utc),
    )


def add_hand(nwb, timestamps, data, *, unit="meters", conversion=1.0) -> None:
    """``processing/behavior/Position/Hand``: ``data`` (T, 2) on ``timestamps`` (s)."""
    module = nwb.create_processing_module(name="behavior", description="behaviour")
    position = Position(name="Position")
    position.add_spatial_series(
        SpatialSeries(
            name="Hand",
            data=data,
            timestamps=timestamps,
            unit=unit,
            conversion=conversion,
            reference_frame="origin",
        )
    )
    module.add(position)


def write_nwb(nwb, path):
    with NWBHDF5IO(str(path), mode="w") as io:
        io.write(nwb)
    return path


def write_minimal(
    path, *, units=True, hand=True, n_trials=3, hand_unit="meters", conversion=1.0, mislabel=1.0
):
    """A hand-made NWB file with only the required parts (no optional trial columns); the
    Hand's data is ``mislabel`` times what its unit and conversion say."""
    nwb = new_nwb("minimal")
    for k in range(n_trials):
        nwb.add_trial(start_time=1.0 * k, stop_time=1.0 * k + 0.5)
    if units:
        nwb.add_unit(spike_times=[0.01, 0.03, 0.035, 1.21])
        nwb.add_unit(spike_times=[0.499, 2.0])
    if hand:
        timestamps = np.arange(0, 3.0, 0.001)
        metres = np.stack([0.1 * timestamps, np.zeros_like(timestamps)], axis=1)
        stored = mislabel * metres / conversion / {"meters": 1.0, "mm": 1e-3}[hand_unit]
        add_hand(nwb, timestamps, stored, unit=hand_unit, conversion=conversion)
    return write_nwb(nwb, path)


def test_a_hand_in_millimetres_labelled_metres_is_warned_about(tmp_path):
    path = write_minimal(tmp_path / "mislabelled.nwb", mislabel=1000.0)  # mm stored as metres
    with pytest.warns(UserWarning, match="unit or conversion is likely wrong"):
        read_session(path)


@pytest.mark.parametrize(("unit", "conversion"), [("meters", 1.0), ("mm", 1.0), ("meters", 0.001)])
def test_file_without_optional_columns(tmp_path, unit, conversion):
    session = read_session(
        write_minimal(tmp_path / "min.nwb", hand_unit=unit, conversion=conversion)
    )
    assert session.n_trials == 3 and session.n_units == 2
    assert session.n_bins == 3 * 25
    assert session.counts[:, 0].sum() == 4 and session.counts[:, 1].sum() == 2
    assert (
        session.counts[0, 0] == 1 and session.counts[1, 0] == 2
    )  # 0.01 in bin 0; 0.03, 0.035 in bin 1
    np.testing.assert_allclose(session.velocity[:, 0], 0.1, atol=1e-9)
    np.testing.assert_allclose(
        session.position[:, 0],
        0.1 * (np.repeat([0, 1, 2], 25) + (np.tile(np.arange(25), 3) + 0.5) * BIN_S),
        atol=1e-4,
    )
    t = session.trials
    assert np.all(t.target_on_bin == NO_EVENT) and np.all(t.move_onset_bin == NO_EVENT)
    assert np.all(t.condition == NO_EVENT) and t.valid.all()
    assert np.all(t.kind == UNKNOWN_KIND)  # real 000070 files have no movement_kind column
    np.testing.assert_allclose(t.target[:, 0], session.position[session.trial_starts[1:] - 1, 0])


def test_bad_files_get_one_clear_error(tmp_path):
    text = tmp_path / "notes.nwb"
    text.write_text("not an HDF5 file")
    cases = {
        "not a readable NWB": text,
        "no such file": tmp_path / "absent.nwb",
        "no units table": write_minimal(tmp_path / "nounits.nwb", units=False),
        "Position": write_minimal(tmp_path / "nohand.nwb", hand=False),
        "empty or missing intervals/trials": write_minimal(tmp_path / "notrials.nwb", n_trials=0),
    }
    for needle, path in cases.items():
        with pytest.raises(DataError, match=needle) as caught:
            read_session(path)
        assert "jenkins data synth" in str(caught.value)


def write_two_blocks(path, *, block_b_at: float, hand_restarts: bool = True):
    """Two recording blocks: trials, Hand samples and spikes of block B on a clock that starts
    again at ``block_b_at`` s (0: restarted, as in some 000070 sessions). Unit 1 is silent in B."""
    nwb = new_nwb("two blocks")
    nwb.add_trial_column(name="go_cue_time", description="go cue (s)")
    for start in [0.0, 1.0, 2.0] + [block_b_at + t for t in (0.3, 1.3)]:
        nwb.add_trial(start_time=start, stop_time=start + 0.5, go_cue_time=start + 0.1)
    nwb.add_unit(spike_times=[0.01, 0.03, 1.21, 2.2] + [block_b_at + t for t in (0.31, 1.45)])
    nwb.add_unit(spike_times=[0.499, 2.0, 2.2])
    a = np.arange(0, 3.0, 0.001)
    b = np.arange(0, 2.0, 0.001)
    times = np.concatenate([a, (block_b_at if hand_restarts else 3.0) + b])
    x = np.concatenate([0.1 * a, 0.05 + 0.2 * b])
    add_hand(nwb, times, np.stack([x, np.zeros_like(x)], axis=1))
    return write_nwb(nwb, path)


def test_a_restarted_clock_reads_as_its_blocks_laid_end_to_end(tmp_path):
    from jenkins_env.data.blocks import BLOCK_GAP_S

    # block A's last trial ends at 2.5 s; the reader puts block B's clock zero BLOCK_GAP_S on
    laid_out = read_session(write_two_blocks(tmp_path / "laid.nwb", block_b_at=2.5 + BLOCK_GAP_S))
    with pytest.warns(UserWarning, match=r"units \[1\] restart a different number of times"):
        restarted = read_session(write_two_blocks(tmp_path / "restart.nwb", block_b_at=0.0))
    assert restarted.n_trials == 5 and restarted.n_bins == 5 * 25
    np.testing.assert_array_equal(restarted.counts, laid_out.counts)
    assert restarted.counts[:, 0].sum() == 6 and restarted.counts[:, 1].sum() == 3
    assert restarted.counts[3 * 25, 0] == 1 and restarted.counts[4 * 25 + 7, 0] == 1
    np.testing.assert_allclose(restarted.velocity, laid_out.velocity, atol=1e-9)
    np.testing.assert_allclose(restarted.velocity[3 * 25 :, 0], 0.2, atol=1e-9)
    np.testing.assert_allclose(restarted.position, laid_out.position, atol=1e-9)
    np.testing.assert_array_equal(restarted.trials.go_cue_bin, 5)
    np.testing.assert_allclose(restarted.trials.start_time, laid_out.trials.start_time)
    assert np.all(np.diff(restarted.trials.start_time) > 0)


def test_a_hand_clock_that_disagrees_with_the_trials_is_refused(tmp_path):
    path = write_two_blocks(tmp_path / "disagree.nwb", block_b_at=0.0, hand_restarts=False)
    with pytest.raises(DataError, match="Hand timestamps restart 0 times but the trials 1 times"):
        read_session(path)


def test_an_nlb_mc_maze_file_reads_with_its_own_names(tmp_path):
    """NLB's MC_Maze layout: hand_pos (mm) as a TimeSeries, move_onset_time, target_on_time."""
    from pynwb import TimeSeries

    nwb = new_nwb("MC_Maze-like")
    for name in ("target_on_time", "go_cue_time", "move_onset_time", "split"):
        nwb.add_trial_column(name=name, description=name)
    for k in range(3):
        start = 1.0 * k
        nwb.add_trial(
            start_time=start,
            stop_time=start + 0.5,
            target_on_time=start + 0.1,
            go_cue_time=start + 0.2,
            move_onset_time=start + 0.3,
            split="train",
        )
    nwb.add_unit(spike_times=[0.01, 1.21])
    timestamps = np.arange(0, 3.0, 0.001)
    module = nwb.create_processing_module(name="behavior", description="behaviour")
    millimetres = np.stack([100.0 * timestamps, 5.0 + 0 * timestamps], axis=1)  # 0.1 m/s
    module.add(TimeSeries(name="hand_pos", data=millimetres, timestamps=timestamps, unit="mm"))
    session = read_session(write_nwb(nwb, tmp_path / "nlb.nwb"))
    assert session.n_trials == 3 and session.n_units == 1 and session.counts.sum() == 2
    np.testing.assert_allclose(session.velocity[:, 0], 0.1, atol=1e-9)
    np.testing.assert_allclose(session.position[:, 1], 0.005, atol=1e-12)
    np.testing.assert_array_equal(session.trials.target_on_bin, 5)
    np.testing.assert_array_equal(session.trials.go_cue_bin, 10)
    np.testing.assert_array_equal(session.trials.move_onset_bin, 15)


def test_trials_shorter_than_a_bin_are_left_out_with_a_warning(tmp_path):
    nwb = new_nwb("short trials")
    for start, stop in [(0.0, 0.5), (1.0, 1.01), (2.0, 1.9), (3.0, 3.5)]:
        nwb.add_trial(start_time=start, stop_time=stop)
    nwb.add_unit(spike_times=[0.01, 1.005, 3.2])
    timestamps = np.arange(0, 4.0, 0.001)
    add_hand(nwb, timestamps, np.stack([0.1 * timestamps, 0 * timestamps], axis=1))
    path = write_nwb(nwb, tmp_path / "short.nwb")
    with pytest.warns(UserWarning, match="2 trials end less than one 20 ms bin"):
        session = read_session(path)
    assert session.n_trials == 2 and list(session.trials.index) == [0, 3]
    assert session.counts.sum() == 2 and np.all(np.diff(session.trial_starts) == 25)

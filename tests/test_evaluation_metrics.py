"""Closed-loop metrics on hand-made trajectories whose values are known."""

import math

import numpy as np
import pytest

from jenkins_env.evaluation.metrics import (
    fitts_itr,
    hold_start_index,
    index_of_difficulty,
    inside_target,
    orbit_count,
    path_efficiency,
    r2_score,
    reach_metrics,
    summarize_reaches,
    track_metrics,
)

DT = 0.02
TARGET = np.array([0.08, 0.0])
RADIUS = 0.01


def straight_reach(steps_to_target: int, hold: int) -> np.ndarray:
    """0 -> 8 cm along x in ``steps_to_target`` equal steps, then ``hold`` steps at the target."""
    x = np.concatenate([np.linspace(0.0, 0.08, steps_to_target + 1), np.full(hold, 0.08)])
    return np.stack([x, np.zeros_like(x)], axis=1)


def test_straight_reach_has_efficiency_one_and_no_dial_in():
    path = straight_reach(8, 10)  # 1 cm per step: enters the 1 cm target at step 7
    m = reach_metrics(path, TARGET, RADIUS, hold_steps=5, dt=DT)
    assert m.success
    assert m.time_to_target_s == pytest.approx(7 * DT)
    assert m.dial_in_time_s == 0.0
    assert m.acquisition_time_s == pytest.approx(7 * DT)
    assert m.path_efficiency == pytest.approx(1.0)
    assert m.orbit_count == 0
    assert m.index_of_difficulty_bits == pytest.approx(math.log2(1 + 0.08 / 0.02))  # 2.32 bits


def test_overshoot_counts_exits_and_dial_in_time():
    # Enter at step 2, overshoot out at 3, back in at 4, out at 5, back in at 6 and hold.
    x = [0.0, 0.04, 0.075, 0.095, 0.085, 0.06, 0.08, 0.08, 0.08, 0.08]
    path = np.stack([x, np.zeros(len(x))], axis=1)
    m = reach_metrics(path, TARGET, RADIUS, hold_steps=4, dt=DT)
    assert m.success
    assert m.time_to_target_s == pytest.approx(2 * DT)
    assert m.dial_in_time_s == pytest.approx(4 * DT)
    assert m.acquisition_time_s == pytest.approx(6 * DT)
    assert m.orbit_count == 2
    travelled = 0.04 + 0.035 + 0.02 + 0.01 + 0.025 + 0.02
    assert m.path_efficiency == pytest.approx(0.08 / travelled)


def test_right_angle_path_efficiency_is_known():
    path = np.array([[0.0, 0.0], [0.03, 0.0], [0.03, 0.04]])
    assert path_efficiency(path) == pytest.approx(0.05 / 0.07)
    assert math.isnan(path_efficiency(np.zeros((4, 2))))


def test_failed_reach_spends_all_its_time_and_scores_no_bits():
    path = np.zeros((50, 2))  # never leaves the centre
    m = reach_metrics(path, TARGET, RADIUS, hold_steps=5, go_index=10, dt=DT)
    assert not m.success and m.bits == 0.0
    assert math.isnan(m.time_to_target_s) and math.isnan(m.dial_in_time_s)
    assert m.acquisition_time_s == pytest.approx(40 * DT)
    assert m.orbit_count == 0


def test_entering_without_holding_is_a_failure_that_orbits():
    x = [0.0, 0.08, 0.1, 0.08, 0.1, 0.08, 0.1]
    m = reach_metrics(np.stack([x, np.zeros(7)], 1), TARGET, RADIUS, hold_steps=2, dt=DT)
    assert not m.success
    assert m.time_to_target_s == pytest.approx(DT)
    assert m.orbit_count == 3


def test_go_index_ignores_what_happens_before_the_cue():
    path = np.concatenate([np.tile(TARGET, (6, 1)), straight_reach(8, 6)])
    m = reach_metrics(path, TARGET, RADIUS, hold_steps=5, go_index=6, dt=DT)
    assert m.time_to_target_s == pytest.approx(7 * DT)


def test_hold_and_inside_helpers():
    inside = np.array([0, 1, 1, 0, 1, 1, 1], dtype=bool)
    assert hold_start_index(inside, 3) == 4
    assert hold_start_index(inside, 2) == 1
    assert hold_start_index(inside, 4) is None
    assert orbit_count(inside, 1, 6) == 1
    moving = np.array([[0.0, 0.0], [1.0, 0.0]])
    np.testing.assert_array_equal(inside_target(moving, moving + [0.5, 0], 0.5), [True, True])
    with pytest.raises(ValueError, match="hold_steps"):
        hold_start_index(inside, 0)


def test_itr_is_bits_over_time():
    assert index_of_difficulty(0.06, 0.02) == pytest.approx(2.0)
    assert fitts_itr([2.0, 2.0, 0.0], [0.5, 0.5, 1.0]) == pytest.approx(2.0)
    assert fitts_itr([], []) == 0.0
    with pytest.raises(ValueError, match="width"):
        index_of_difficulty(0.1, 0.0)


def test_summary_of_one_clean_and_one_failed_reach():
    clean = reach_metrics(straight_reach(8, 10), TARGET, RADIUS, hold_steps=5, dt=DT)
    failed = reach_metrics(np.zeros((20, 2)), TARGET, RADIUS, hold_steps=5, dt=DT)
    summary = summarize_reaches([clean, failed])
    assert summary["success_rate"] == 0.5
    assert summary["path_efficiency"] == pytest.approx(1.0)
    assert summary["itr_bits_per_s"] == pytest.approx(math.log2(5) / (7 * DT + 20 * DT))


def test_decoded_r2_and_tracking():
    t = np.linspace(0, 2 * np.pi, 100)
    intended = np.stack([np.cos(t), np.sin(t)], 1)
    assert r2_score(intended, intended) == 1.0
    assert r2_score(intended, np.zeros_like(intended)) < 0.0
    circle = 0.05 * intended
    m = track_metrics(circle + [0.003, 0.004], circle, radius=0.01)
    assert m.tracking_error_m == pytest.approx(0.005)
    assert m.time_on_target == 1.0


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="shape"):
        reach_metrics(np.zeros(5), TARGET, RADIUS, hold_steps=2)
    with pytest.raises(ValueError, match="go_index"):
        reach_metrics(np.zeros((5, 2)), TARGET, RADIUS, hold_steps=2, go_index=5)
    with pytest.raises(ValueError, match="target path"):
        track_metrics(np.zeros((5, 2)), np.zeros((4, 2)), 0.01)

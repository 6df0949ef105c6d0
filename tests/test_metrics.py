import numpy as np
import pytest

from jenkins_env.evaluation.metrics import r2_per_dim, r2_score


def test_r2_matches_the_definition_on_known_values():
    y = np.array([[1.0, 0.0], [2.0, 1.0], [3.0, 2.0], [4.0, 5.0]])
    pred = np.array([[1.0, 0.5], [2.5, 1.0], [2.5, 2.0], [4.0, 4.0]])
    ss_res = ((y - pred) ** 2).sum(0)
    ss_tot = ((y - y.mean(0)) ** 2).sum(0)
    np.testing.assert_allclose(r2_per_dim(y, pred), 1 - ss_res / ss_tot)
    assert r2_score(y, pred) == pytest.approx(np.mean(1 - ss_res / ss_tot))


def test_r2_of_predicting_the_mean_is_zero_and_perfect_is_one():
    y = np.random.default_rng(0).normal(size=(100, 2))
    assert r2_score(y, np.broadcast_to(y.mean(0), y.shape)) == pytest.approx(0.0, abs=1e-12)
    assert r2_score(y, y) == 1.0


def test_r2_refuses_mismatched_shapes():
    with pytest.raises(ValueError, match="shape"):
        r2_score(np.zeros((3, 2)), np.zeros((3,)))

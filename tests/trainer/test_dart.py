"""DART's Σ̂ and the paper's shrinkage against hand-computed examples."""

import numpy as np
import pytest

from tests.trainer.conftest import tiny_config
from trainer.dart import EPSILON, estimate, shrink, trajectory_covariance
from trainer.runtime import PolicyRuntime
from trainer.train import train


def test_covariance_averages_each_trajectory_by_its_own_length():
    a = np.array([[1.0, 0.0], [1.0, 0.0]])  # 2 steps, error (1, 0): (1/2)(2 * e e^T)
    b = np.array([[0.0, 2.0]] * 4)  # 4 steps, error (0, 2)
    sigma = trajectory_covariance([a, b])
    assert np.allclose(sigma, [[0.5, 0.0], [0.0, 2.0]])  # mean of diag(1,0) and diag(0,4)


def test_the_mean_is_not_subtracted_bias_counts_as_noise():
    bias = np.full((10, 2), 0.3)
    assert np.allclose(trajectory_covariance([bias]), np.full((2, 2), 0.09))


def test_shrinkage_by_hand():
    sigma_hat = np.array([[0.04, 0.01], [0.01, 0.02]])
    alpha, T = 2.0, 100.0
    expected = alpha / (T * 0.06) * sigma_hat + EPSILON * np.eye(2)
    out = shrink(sigma_hat, alpha, T)
    assert np.allclose(out, expected)
    assert np.trace(out) == pytest.approx(alpha / T + 2 * EPSILON)


def test_rank_deficient_sigma_keeps_its_direction():
    sigma_hat = np.array([[0.09, 0.0], [0.0, 0.0]])  # errors in steering only
    out = shrink(sigma_hat, 2.0, 50.0)
    assert np.allclose(out, [[2.0 / 50 + EPSILON, 0.0], [0.0, EPSILON]])
    assert np.all(np.linalg.eigvalsh(out) > 0)  # still positive definite thanks to εI


def test_zero_trace_falls_back_to_isotropic_noise_of_the_same_total():
    out = shrink(np.zeros((2, 2)), 2.0, 40.0)
    assert np.allclose(out, np.eye(2) * (2.0 / 40 / 2 + EPSILON))
    assert np.trace(out) == pytest.approx(2.0 / 40 + 2 * EPSILON)


@pytest.mark.parametrize("alpha,T", [(2.0, 1200.0), (0.5, 37.0), (4.0, 600.0)])
def test_trace_of_sigma_alpha_is_alpha_over_T(alpha, T):
    rng = np.random.default_rng(0)
    m = rng.normal(size=(2, 2))
    out = shrink(m @ m.T, alpha, T)
    assert np.trace(out) - 2 * EPSILON == pytest.approx(alpha / T)


def test_bad_arguments():
    with pytest.raises(ValueError):
        shrink(np.eye(2), -1.0, 10.0)
    with pytest.raises(ValueError):
        trajectory_covariance([np.zeros((0, 2))])


def test_estimate_on_held_out_episodes_in_eval_mode(tiny_view, tmp_path):
    ckpt = train(tiny_view, tiny_config(), tmp_path / "p.ckpt", progress=False, max_steps=2)
    rt = PolicyRuntime.load(ckpt.checkpoint)
    est = estimate(rt, tiny_view, alpha=2.0, per_task=True)
    assert est.samples == len(tiny_view.val_indices)
    assert est.trajectories == len(set(tiny_view.episode_index[tiny_view.val_indices]))
    assert np.trace(est.sigma_alpha) == pytest.approx(2.0 / est.horizon + 2 * EPSILON)
    again = estimate(rt, tiny_view, alpha=2.0)  # eval mode: no dropout, same answer
    assert np.allclose(again.sigma_hat, est.sigma_hat)
    assert set(est.per_task) <= {"traverse_hallway", "traverse_classroom", "to_classroom",
                                 "to_hallway"}

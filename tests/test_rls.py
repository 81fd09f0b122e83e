"""RLS-PAA: the pure step, recovery and tracking of linear weights, covariance safeguards, rejected samples."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workmate.errors import ArrayInputError, ConfigError
from workmate.prediction import RLSAdapter, RLSConfig, RLSStats, rls_step


def regressors(rng: np.random.Generator, n: int, p: int) -> np.ndarray:
    """n regressors of a tanh layer of p - 1 units plus the bias 1."""
    return np.c_[np.tanh(rng.standard_normal((n, p - 1))), np.ones(n)]


def symmetric_error(F: np.ndarray) -> float:
    return float(np.abs(F - F.T).max() / np.abs(F).max())


# -- rls_step ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("lam", "theta", "F"),
    [
        # denom = 1 + 1 = 2, e = 2: theta = 2 / 2, F = (1 - 1/2) / 1
        (1.0, 1.0, 0.5),
        # denom = 0.5 + 1 = 1.5: theta = 2 / 1.5, F = (1 - 1/1.5) / 0.5
        (0.5, 4 / 3, 2 / 3),
    ],
)
def test_rls_step_reference_values(lam: float, theta: float, F: float) -> None:
    theta_new, F_new = rls_step([[0.0]], [[1.0]], [1.0], [2.0], lam)
    np.testing.assert_allclose(theta_new, [[theta]], rtol=1e-15)
    np.testing.assert_allclose(F_new, [[F]], rtol=1e-15)


@settings(max_examples=40, deadline=None)
@given(
    p=st.integers(1, 8),
    m=st.integers(1, 5),
    lam=st.floats(0.5, 1.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_rls_step_is_pure_and_matches_both_gain_forms(p: int, m: int, lam: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((p, p))
    theta, F, phi, y = rng.standard_normal((p, m)), A @ A.T + np.eye(p), rng.standard_normal(p), rng.standard_normal(m)
    inputs = [theta, F, phi, y]
    before = [a.copy() for a in inputs]
    theta_new, F_new = rls_step(theta, F, phi, y, lam)
    for a, b in zip(inputs, before, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not any(np.shares_memory(out, a) for out in (theta_new, F_new) for a in inputs)
    # theta + F_new phi e^T == theta + F_old phi e^T / (lam + phi^T F_old phi)
    e = y - theta.T @ phi
    np.testing.assert_allclose(theta_new, theta + np.outer(F_new @ phi, e), rtol=1e-9, atol=1e-9)
    # F_new^-1 = lam F^-1 + phi phi^T (matrix inversion lemma)
    np.testing.assert_allclose(np.linalg.inv(F_new), lam * np.linalg.inv(F) + np.outer(phi, phi), rtol=1e-8, atol=1e-8)
    np.testing.assert_array_equal(F_new, F_new.T)


def test_rls_step_resymmetrizes_its_output() -> None:
    F = np.array([[2.0, 0.5], [0.3, 1.0]])
    _, F_new = rls_step(np.zeros((2, 1)), F, [0.0, 0.0], [0.0], 0.9)
    np.testing.assert_allclose(F_new, np.array([[2.0, 0.4], [0.4, 1.0]]) / 0.9, rtol=1e-15)


@settings(max_examples=30, deadline=None)
@given(
    p=st.integers(1, 12),
    m=st.integers(1, 6),
    lam=st.sampled_from([1.0, 0.99]),
    seed=st.integers(0, 2**32 - 1),
)
def test_rls_recovers_linear_weights(p: int, m: int, lam: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    W = rng.standard_normal((p, m))
    theta, F = np.zeros((p, m)), 1e6 * np.eye(p)
    for phi in rng.standard_normal((20 * p + 50, p)):
        theta, F = rls_step(theta, F, phi, W.T @ phi, lam)
    np.testing.assert_allclose(theta, W, rtol=0, atol=1e-6)


def test_forgetting_tracks_a_weight_change_and_lam_1_lags() -> None:
    p, m = 6, 3
    rng = np.random.default_rng(7)
    W, W2 = 0.05 * rng.standard_normal((p, m)), 0.05 * rng.standard_normal((p, m))
    phis = regressors(rng, 600, p)
    errors = {}
    for lam in (0.95, 1.0):
        rls = RLSAdapter(np.zeros((p, m)), RLSConfig(lam=lam))
        for k, phi in enumerate(phis):
            # targets within max_error (1 m): a realistic change of behaviour, not an outlier
            assert rls.update(phi, (W if k < 300 else W2).T @ phi)
        errors[lam] = np.abs(rls.theta - W2).max() / np.abs(W2 - W).max()
    assert errors[0.95] < 1e-4
    assert errors[1.0] > 0.2
    assert errors[1.0] > 1e3 * errors[0.95]


# -- RLSAdapter: the wrapper is the pure step -------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [1.0, 0.97])
def test_adapter_update_equals_pure_step(lam: float) -> None:
    p, m = 7, 4
    rng = np.random.default_rng(3)
    theta0 = rng.standard_normal((p, m))
    rls = RLSAdapter(theta0, RLSConfig(lam=lam, F0=0.5, trace_max=math.inf, max_error=math.inf))
    theta, F = theta0, 0.5 * np.eye(p)
    for phi in regressors(rng, 200, p):
        y = rng.standard_normal(m)
        np.testing.assert_array_equal(rls.predict(phi), theta.T @ phi)
        assert rls.update(phi, y)
        theta, F = rls_step(theta, F, phi, y, lam)
        np.testing.assert_array_equal(rls.theta, theta)
        np.testing.assert_array_equal(rls.F, F)
    assert rls.stats == RLSStats(updates=200)


def test_adapter_views_are_read_only_snapshots_and_reset_restores() -> None:
    theta0 = np.arange(6.0).reshape(3, 2)
    rls = RLSAdapter(theta0, RLSConfig(F0=2.0, max_error=math.inf))
    theta0[0, 0] = 99.0  # the adapter keeps its own copy
    theta, F = rls.theta, rls.F
    with pytest.raises(ValueError):
        theta[0, 0] = 1.0
    with pytest.raises(ValueError):
        F[0, 0] = 1.0
    assert rls.update([0.5, -0.2, 1.0], [0.1, 0.2])
    assert rls.stats.updates == 1
    assert not np.array_equal(rls.theta, theta)
    np.testing.assert_array_equal(theta, np.arange(6.0).reshape(3, 2))  # the snapshot did not change
    rls.reset()
    np.testing.assert_array_equal(rls.theta, np.arange(6.0).reshape(3, 2))
    np.testing.assert_array_equal(rls.F, 2.0 * np.eye(3))
    assert rls.stats == RLSStats()


# -- covariance safeguards --------------------------------------------------------------------------------------------
def test_covariance_stays_symmetric_positive_definite_and_bounded_without_excitation() -> None:
    p, m, trace_max = 41, 3, 100.0
    rng = np.random.default_rng(11)
    phi = regressors(rng, 1, p)[0]  # constant: excites one direction of 41
    W = 0.05 * rng.standard_normal((p, m))
    rls = RLSAdapter(np.zeros((p, m)), RLSConfig(lam=0.95, trace_max=trace_max))
    for k in range(10_000):
        assert rls.update(phi, W.T @ phi)
        F = rls.F
        assert symmetric_error(F) <= 1e-12
        assert np.trace(F) <= trace_max * (1 + 1e-12)
        if k % 500 == 499:
            assert np.linalg.eigvalsh(F).min() > 0
    stats = rls.stats
    assert stats.trace_clamps > 9_900
    assert stats.covariance_resets == 0
    assert np.trace(rls.F) == pytest.approx(trace_max, rel=1e-12)
    # while the limit holds, the rescaling (by about lam per step) cancels the forgetting: the error along phi
    # shrinks like 1 / k, as with lam = 1
    np.testing.assert_allclose(rls.predict(phi), W.T @ phi, atol=1e-5)
    # without the limit the unexcited directions wind up: F grows by 1 / lam per step
    theta, F = np.zeros((p, m)), np.eye(p)
    for _ in range(2_000):
        theta, F = rls_step(theta, F, phi, W.T @ phi, 0.95)
    assert np.trace(F) > 1e40


def test_eigenvalue_floor_resets_the_covariance_within_cholesky_every_updates() -> None:
    p, m, floor, every = 5, 2, 1e-3, 10
    rng = np.random.default_rng(5)
    rls = RLSAdapter(np.zeros((p, m)), RLSConfig(lam=1.0, F_min_eig=floor, max_error=math.inf, cholesky_every=every))
    below = 0  # consecutive updates after which lam_min(F) <= floor
    for phi in rng.standard_normal((3_000, p)):  # with lam = 1, F shrinks like 1 / k
        resets = rls.stats.covariance_resets
        assert rls.update(phi, rng.standard_normal(m))
        lam_min = np.linalg.eigvalsh(rls.F).min()
        if rls.stats.covariance_resets > resets:
            assert lam_min > floor
            assert np.trace(rls.F) > (p - 1) * 1.0  # back at (about) F0 I
        below = below + 1 if lam_min <= floor else 0
        assert below < every
    assert rls.stats.covariance_resets >= 2


def test_indefinite_covariance_is_reset_before_it_reaches_theta() -> None:
    # Such an F cannot arise through the public API; it is planted to exercise the guards (white box).
    p, m = 3, 2
    rls = RLSAdapter(np.zeros((p, m)), RLSConfig(lam=1.0, cholesky_every=1000))
    rls._F = -np.eye(p)  # Rayleigh quotient along phi <= 0: reset before the update
    assert rls.update([1.0, 0.0, 0.0], [0.5, -0.5])
    # the update is made with F0 I: gain 1 / (1 + 1) on the error
    np.testing.assert_allclose(rls.theta, [[0.25, -0.25], [0, 0], [0, 0]], rtol=1e-15)
    assert rls.stats.covariance_resets == 1
    # positive diagonal and Rayleigh quotient along phi, yet indefinite (eigenvalues 2, 2, -1): only Cholesky sees it
    bad = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, -1.0], [1.0, -1.0, 1.0]])
    assert np.linalg.eigvalsh(bad).min() < 0
    rls = RLSAdapter(np.zeros((p, m)), RLSConfig(lam=1.0, cholesky_every=1))
    rls._F = bad
    assert rls.update([1e-6, 0.0, 0.0], [0.0, 0.0])
    assert rls.stats.covariance_resets == 1
    np.testing.assert_array_equal(rls.F, np.eye(p))
    # a non-finite F is reset too
    rls._F = np.full((p, p), np.inf)
    theta = rls.theta
    with np.errstate(invalid="ignore"):  # inf * 0 in F phi
        assert rls.update([1.0, 0.0, 0.0], [0.0, 0.0])
    assert rls.stats.covariance_resets == 2
    assert np.isfinite(rls.theta).all() and np.isfinite(rls.F).all()
    np.testing.assert_array_equal(rls.theta, theta)


# -- rejected samples -------------------------------------------------------------------------------------------------
def trained_adapter() -> tuple[RLSAdapter, np.ndarray]:
    p, m = 5, 3
    rng = np.random.default_rng(2)
    W = 0.1 * rng.standard_normal((p, m))
    rls = RLSAdapter(np.zeros((p, m)), RLSConfig(lam=0.99, max_error=0.5))
    for phi in regressors(rng, 50, p):
        assert rls.update(phi, W.T @ phi)
    return rls, regressors(rng, 1, p)[0]


@pytest.mark.parametrize(
    ("where", "value"),
    [("phi", math.nan), ("phi", math.inf), ("y", math.nan), ("y", -math.inf)],
)
def test_non_finite_samples_never_enter_the_weights(where: str, value: float) -> None:
    rls, phi = trained_adapter()
    theta, F, stats = rls.theta, rls.F, rls.stats
    y = rls.predict(phi)
    (phi if where == "phi" else y)[1] = value
    assert rls.update(phi, y) is False
    np.testing.assert_array_equal(rls.theta, theta)
    np.testing.assert_array_equal(rls.F, F)
    assert rls.stats.rejected_nonfinite == stats.rejected_nonfinite + 1
    assert rls.stats.updates == stats.updates
    assert rls.stats.rejected_outlier == 0


def test_absurd_targets_are_rejected_and_plausible_ones_applied() -> None:
    rls, phi = trained_adapter()
    theta, F, stats = rls.theta, rls.F, rls.stats
    y = rls.predict(phi)
    y[2] += 3.0  # 3 m off in one output
    assert rls.update(phi, y) is False
    np.testing.assert_array_equal(rls.theta, theta)
    np.testing.assert_array_equal(rls.F, F)
    assert rls.stats.rejected_outlier == stats.rejected_outlier + 1 == 1
    assert rls.stats.updates == stats.updates
    y[2] -= 2.6  # 0.4 m off: within max_error = 0.5
    assert rls.update(phi, y) is True
    assert rls.stats.updates == stats.updates + 1
    assert not np.array_equal(rls.theta, theta)


def test_shapes_are_checked() -> None:
    rls = RLSAdapter(np.zeros((4, 2)))
    with pytest.raises(ArrayInputError, match=r"phi must have shape \(4,\)"):
        rls.predict(np.zeros(3))
    with pytest.raises(ArrayInputError, match=r"y must have shape \(2,\)"):
        rls.update(np.zeros(4), np.zeros((2, 1)))


# -- configuration ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs",
    [
        {"lam": 0.0},
        {"lam": 1.01},
        {"lam": math.nan},
        {"lam": "0.99"},
        {"F0": 0.0},
        {"F0": -1.0},
        {"F0": math.inf},
        {"trace_max": 0.0},
        {"trace_max": math.nan},
        {"F_min_eig": -1e-9},
        {"F_min_eig": 1.0},  # not below F0 = 1
        {"F_min_eig": math.nan},
        {"max_error": 0.0},
        {"max_error": math.nan},
        {"max_error": True},
        {"cholesky_every": 0},
        {"cholesky_every": 2.5},
    ],
)
def test_config_validation(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ConfigError, match=f"RLSConfig.{next(iter(kwargs))}"):
        RLSConfig(**kwargs)


def test_config_accepts_its_documented_range() -> None:
    assert RLSConfig().lam == 0.999
    RLSConfig(lam=1.0, trace_max=math.inf, max_error=math.inf, F0=1e-3, F_min_eig=0.0, cholesky_every=1)
    with pytest.raises(ValueError):  # ConfigError is a ValueError
        RLSConfig(lam=2)


@pytest.mark.parametrize(
    ("theta0", "config", "match"),
    [
        (np.zeros(4), RLSConfig(), "theta0"),
        (np.zeros((0, 3)), RLSConfig(), "theta0"),
        (np.full((2, 2), np.nan), RLSConfig(), "theta0"),
        (np.zeros((41, 90)), RLSConfig(F0=10.0, trace_max=100.0), "trace_max"),
    ],
)
def test_adapter_validation(theta0: np.ndarray, config: RLSConfig, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        RLSAdapter(theta0, config)

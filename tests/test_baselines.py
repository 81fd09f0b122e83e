"""The motion baselines (1-NN on resampled clips, logistic regression on window statistics) on synthetic clips
whose classes are known."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workmate.errors import ConfigError
from workmate.recognition.baselines import (
    NearestNeighbour,
    WindowLogistic,
    make_baseline,
    prefix_statistics,
    resample,
    segments,
    window_statistics,
)


def clip(label: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Label 0: feature 0 rises from 0 to 1; label 1: it falls from 1 to 0; label 2: it stays at 0.5 while feature
    1 rises. Small noise, any length."""
    u = np.linspace(0.0, 1.0, n)
    x = np.zeros((n, 2))
    if label == 0:
        x[:, 0] = u
    elif label == 1:
        x[:, 0] = 1.0 - u
    else:
        x[:, 0], x[:, 1] = 0.5, u
    return x + rng.normal(0.0, 0.02, x.shape)


def dataset(seed: int, per_class: int = 6) -> list[tuple[np.ndarray, int]]:
    rng = np.random.default_rng(seed)
    return [(clip(c, int(rng.integers(15, 60)), rng), c) for c in range(3) for _ in range(per_class)]


def test_segments_cut_frame_labels_into_runs_and_drop_unlabelled() -> None:
    X = np.arange(14, dtype=float).reshape(7, 2)
    out = segments(X, np.array([0, 0, -1, 1, 1, 1, 0]))
    assert [(s.shape[0], y) for s, y in out] == [(2, 0), (3, 1), (1, 0)]
    np.testing.assert_array_equal(out[1][0], X[3:6])
    assert [y for _, y in segments(X, 4)] == [4]


def test_resample_of_a_ramp_is_the_evenly_spaced_ramp() -> None:
    X = np.c_[np.linspace(0, 7, 8), np.linspace(0, 7, 8) ** 2]
    r = resample(X, 15)
    np.testing.assert_allclose(r[:, 0], np.linspace(0, 7, 15))
    np.testing.assert_allclose(r[[0, -1], 1], [0.0, 49.0])
    # between samples, linear interpolation of x^2: at 0.5, (0 + 1) / 2
    np.testing.assert_allclose(resample(X[:2], 3)[1, 1], 0.5)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 30), st.integers(0, 2**31 - 1), st.one_of(st.none(), st.integers(1, 10)))
def test_prefix_statistics_equal_the_statistics_of_each_prefix(n: int, seed: int, window: int | None) -> None:
    X = np.random.default_rng(seed).normal(3.0, 2.0, (n, 3))
    S = prefix_statistics(X, window)
    for k in range(n):
        lo = 0 if window is None else max(0, k + 1 - window)
        np.testing.assert_allclose(S[k], window_statistics(X[lo : k + 1]), atol=1e-9)


@pytest.mark.parametrize("name", ["nearest_neighbour", "window_logistic"])
def test_baselines_classify_clips_whose_class_is_known(name: str) -> None:
    b = make_baseline(name).fit(dataset(0))
    test = dataset(1)
    pred = b.predict([x for x, _ in test])
    np.testing.assert_array_equal(pred, [y for _, y in test])


@pytest.mark.parametrize("name", ["nearest_neighbour", "window_logistic"])
def test_prefix_predictions_are_the_predictions_of_each_prefix(name: str) -> None:
    b = make_baseline(name).fit(dataset(2))
    X = clip(1, 25, np.random.default_rng(3))
    online = b.predict_prefixes(X)
    np.testing.assert_array_equal(online, b.predict([X[: k + 1] for k in range(len(X))]))
    assert online[-1] == 1


def test_nearest_neighbour_separates_by_shape_not_by_length() -> None:
    """A rising ramp 5 times longer than every training clip is still a rising ramp after resampling."""
    rng = np.random.default_rng(4)
    train = [(clip(c, 20, rng), c) for c in (0, 1) for _ in range(3)]
    nn = NearestNeighbour().fit(train)
    assert nn.predict([clip(0, 100, rng), clip(1, 100, rng)]).tolist() == [0, 1]


def test_window_logistic_uses_the_window_only() -> None:
    """A clip that rose long ago and has been still since: over a short window it is the still class."""
    rng = np.random.default_rng(5)
    train = dataset(6)
    full = WindowLogistic().fit(train)
    short = WindowLogistic(window=8).fit(train)
    x = np.r_[clip(0, 30, rng), np.tile([[0.5, 1.0]], (30, 1))]
    assert short.predict([x])[0] == 2
    assert full.predict([x[:30]])[0] == 0


def test_baselines_refuse_what_they_cannot_learn_from() -> None:
    X = np.zeros((5, 2))
    with pytest.raises(ConfigError, match="at least 2"):
        NearestNeighbour().fit([(X, 0), (X, 0)])
    with pytest.raises(ConfigError, match="no labelled"):
        WindowLogistic().fit([(X, np.full(5, -1))])
    with pytest.raises(ConfigError, match="points"):
        NearestNeighbour(points=1)
    with pytest.raises(ConfigError, match="not fitted"):
        NearestNeighbour().predict([X])
    with pytest.raises(ConfigError, match="unknown baseline"):
        make_baseline("svm")

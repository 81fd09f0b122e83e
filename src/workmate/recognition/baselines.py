"""Simple motion classifiers that every learned motion model is reported beside (DESIGN.md, "Real people, real
data"): 1-nearest-neighbour on clips resampled to a fixed length, and a logistic regression on window statistics.

Both take what the LSTM takes: per-frame feature sequences ``X`` of shape (T, d) (the features of
:class:`~workmate.perception.features.FeatureExtractor` over the frames the
:class:`~workmate.perception.stream.StreamCleaner` accepts), each with one label per clip (an int) or one per
frame (an int array of shape (T,), -1 for unlabelled). A frame-labelled sequence is cut into *segments*, the runs
of one label; each segment is a training clip.

Streaming, as the LSTM runs: at frame k a baseline sees only the prefix ``X[:k + 1]`` (the whole prefix since the
start, or its last ``window`` frames when ``window`` is given) and predicts from it alone
(:meth:`predict_prefixes` gives that prediction at every frame). So that a short prefix meets references like
itself, training uses each clip's prefixes at :data:`TRAIN_FRACTIONS` of its length as well as the whole clip.

* :class:`NearestNeighbour`: every feature standardized (training mean and std), the sequence linearly resampled
  to ``points`` (20, as the card-task data set's reference) equally spaced samples from its first to its last
  frame, flattened; the label of the training reference at the smallest Euclidean distance (ties: the first).
* :class:`WindowLogistic`: per feature over the window, the mean, standard deviation, minimum, maximum and the
  displacement (last - first): 5 d statistics, standardized on the training windows, into scikit-learn's
  multinomial logistic regression (L2, ``C``). scikit-learn is imported when a model is fitted, never at import.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from workmate.errors import ConfigError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
#: A training sequence: features (T, d) and one label (int) or one label per frame (T,), -1 unlabelled.
LabelledClip = tuple[npt.ArrayLike, "int | npt.ArrayLike"]
#: Prefix lengths (shares of each training clip) added as training references, besides the whole clip.
TRAIN_FRACTIONS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
#: Samples per resampled clip (the card-task data set's 1-NN reference uses 20).
DEFAULT_POINTS = 20
STAT_NAMES = ("mean", "std", "min", "max", "displacement")


def segments(X: npt.ArrayLike, y: int | npt.ArrayLike) -> list[tuple[FloatArray, int]]:
    """The clips of one labelled sequence: the whole of ``X`` with an int label, or the runs of one label of a
    per-frame label array (unlabelled frames, -1, split runs and are left out)."""
    Xa = np.asarray(X, dtype=np.float64)
    if Xa.ndim != 2 or len(Xa) == 0:
        raise ConfigError(f"features must have shape (T, d) with T >= 1, got {Xa.shape}")
    ya = np.asarray(y)
    if ya.ndim == 0:
        return [(Xa, int(ya))] if int(ya) >= 0 else []
    if ya.shape != (len(Xa),):
        raise ConfigError(f"labels must be one int or one per frame ({len(Xa)}), got shape {ya.shape}")
    ya = ya.astype(np.int64)
    cuts = np.flatnonzero(np.diff(ya)) + 1
    out = []
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(ya)], strict=True):
        if ya[a] >= 0:
            out.append((Xa[a:b], int(ya[a])))
    return out


def _training_clips(clips: Sequence[LabelledClip]) -> tuple[list[FloatArray], IntArray, int]:
    """Every segment and its prefixes at TRAIN_FRACTIONS, with labels; and the feature dimension."""
    Xs: list[FloatArray] = []
    ys: list[int] = []
    for X, y in clips:
        for seg, label in segments(X, y):
            n = len(seg)
            lengths = sorted({max(1, int(np.ceil(f * n))) for f in TRAIN_FRACTIONS} | {n})
            for m in lengths:
                Xs.append(seg[:m])
                ys.append(label)
    if not Xs:
        raise ConfigError("no labelled training frames: a baseline needs at least one labelled clip")
    d = Xs[0].shape[1]
    if any(x.shape[1] != d for x in Xs):
        raise ConfigError(f"training clips disagree on the feature dimension: {sorted({x.shape[1] for x in Xs})}")
    if len(set(ys)) < 2:
        raise ConfigError(f"training clips show {len(set(ys))} label(s); a classifier needs at least 2")
    return Xs, np.array(ys, dtype=np.int64), d


def resample(X: npt.ArrayLike, points: int = DEFAULT_POINTS) -> FloatArray:
    """``X`` (T, d) linearly interpolated at ``points`` equally spaced times from its first to its last frame."""
    Xa = np.asarray(X, dtype=np.float64)
    out: FloatArray = _resample_prefixes(Xa, np.array([len(Xa)]), points)[0]
    return out


def _resample_prefixes(X: FloatArray, ends: IntArray, points: int, starts: IntArray | None = None) -> FloatArray:
    """For each prefix ``X[start:end]``: its resampling at ``points`` samples, shape (len(ends), points, d)."""
    s = np.zeros_like(ends) if starts is None else starts
    u = np.linspace(0.0, 1.0, points)
    pos = s[:, None] + u[None, :] * (ends - 1 - s)[:, None]  # fractional frame index of each sample
    i0 = np.floor(pos).astype(np.int64)
    i1 = np.minimum(i0 + 1, ends[:, None] - 1)
    f = (pos - i0)[..., None]
    return np.asarray(X[i0] * (1.0 - f) + X[i1] * f, dtype=np.float64)


def _prefix_starts(n: int, window: int | None) -> IntArray:
    k = np.arange(n, dtype=np.int64)
    return np.zeros(n, dtype=np.int64) if window is None else np.maximum(0, k + 1 - window)


def _check_window(window: int | None) -> None:
    if window is not None and window < 1:
        raise ConfigError(f"window {window}: allowed: None (the whole prefix) or an integer >= 1 (frames)")


@dataclass
class NearestNeighbour:
    """1-NN on sequences resampled to ``points`` samples (standardized features; Euclidean distance)."""

    points: int = DEFAULT_POINTS
    window: int | None = None
    _mean: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False)
    _std: FloatArray = field(default_factory=lambda: np.ones(0), repr=False)
    _refs: FloatArray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    _labels: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)

    def __post_init__(self) -> None:
        if self.points < 2:
            raise ConfigError(f"points {self.points}: allowed: an integer >= 2 (samples per resampled clip)")
        _check_window(self.window)

    def fit(self, clips: Sequence[LabelledClip]) -> NearestNeighbour:
        Xs, ys, _ = _training_clips(clips)
        if self.window is not None:
            Xs = [x[-self.window :] for x in Xs]
        allX = np.concatenate(Xs)
        self._mean = allX.mean(axis=0)
        self._std = np.where(allX.std(axis=0) > 1e-12, allX.std(axis=0), 1.0)
        self._refs = np.stack([resample((x - self._mean) / self._std, self.points).ravel() for x in Xs])
        self._labels = ys
        return self

    def _check_fitted(self) -> None:
        if len(self._labels) == 0:
            raise ConfigError("NearestNeighbour: not fitted; call fit first")

    def _nearest(self, Q: FloatArray) -> IntArray:
        out = np.empty(len(Q), dtype=np.int64)
        r2 = np.einsum("ij,ij->i", self._refs, self._refs)
        for a in range(0, len(Q), 512):
            q = Q[a : a + 512]
            # ||q - r||^2 = ||q||^2 - 2 q.r + ||r||^2; ||q||^2 does not change the argmin
            out[a : a + 512] = self._labels[np.argmin(r2[None, :] - 2.0 * q @ self._refs.T, axis=1)]
        return out

    def predict(self, clips: Sequence[npt.ArrayLike]) -> IntArray:
        """The label of each whole clip (its last ``window`` frames when set)."""
        self._check_fitted()
        rows = []
        for X in clips:
            Xa = np.asarray(X, dtype=np.float64)
            if self.window is not None:
                Xa = Xa[-self.window :]
            rows.append(resample((Xa - self._mean) / self._std, self.points).ravel())
        return self._nearest(np.stack(rows))

    def predict_prefixes(self, X: npt.ArrayLike) -> IntArray:
        """At every frame k, the label predicted from the prefix seen so far, shape (T,)."""
        self._check_fitted()
        Xa = (np.asarray(X, dtype=np.float64) - self._mean) / self._std
        n = len(Xa)
        ends = np.arange(1, n + 1, dtype=np.int64)
        Q = _resample_prefixes(Xa, ends, self.points, _prefix_starts(n, self.window)).reshape(n, -1)
        return self._nearest(Q)


def window_statistics(X: npt.ArrayLike) -> FloatArray:
    """Mean, std, min, max and last - first of each feature over the window ``X`` (T, d): shape (5 d,)."""
    Xa = np.asarray(X, dtype=np.float64)
    return np.concatenate([Xa.mean(0), Xa.std(0), Xa.min(0), Xa.max(0), Xa[-1] - Xa[0]])


def prefix_statistics(X: npt.ArrayLike, window: int | None = None) -> FloatArray:
    """:func:`window_statistics` of every prefix ``X[:k + 1]`` (its last ``window`` frames when set): (T, 5 d)."""
    Xa = np.asarray(X, dtype=np.float64)
    n = len(Xa)
    if window is not None:
        return np.stack([window_statistics(Xa[max(0, k + 1 - window) : k + 1]) for k in range(n)])
    count = np.arange(1, n + 1, dtype=np.float64)[:, None]
    mean = np.cumsum(Xa, axis=0) / count
    # running variance about the running mean, E[x^2] - E[x]^2 on centred data (centred by the first frame)
    Xc = Xa - Xa[0]
    var = np.maximum(np.cumsum(Xc**2, axis=0) / count - (np.cumsum(Xc, axis=0) / count) ** 2, 0.0)
    return np.concatenate(
        [mean, np.sqrt(var), np.minimum.accumulate(Xa), np.maximum.accumulate(Xa), Xa - Xa[0]], axis=1
    )


@dataclass
class WindowLogistic:
    """Multinomial logistic regression on standardized window statistics (:func:`window_statistics`)."""

    C: float = 1.0
    window: int | None = None
    max_iter: int = 2000
    _mean: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False)
    _std: FloatArray = field(default_factory=lambda: np.ones(0), repr=False)
    _model: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not (self.C > 0 and np.isfinite(self.C)):
            raise ConfigError(f"C {self.C!r}: allowed: a finite number > 0 (inverse L2 strength)")
        _check_window(self.window)

    def fit(self, clips: Sequence[LabelledClip]) -> WindowLogistic:
        from sklearn.linear_model import LogisticRegression  # type: ignore[import-untyped]

        Xs, ys, _ = _training_clips(clips)
        if self.window is not None:
            Xs = [x[-self.window :] for x in Xs]
        S = np.stack([window_statistics(x) for x in Xs])
        self._mean = S.mean(axis=0)
        self._std = np.where(S.std(axis=0) > 1e-12, S.std(axis=0), 1.0)
        self._model = LogisticRegression(C=self.C, max_iter=self.max_iter).fit((S - self._mean) / self._std, ys)
        return self

    def _classify(self, S: FloatArray) -> IntArray:
        if self._model is None:
            raise ConfigError("WindowLogistic: not fitted; call fit first")
        return np.asarray(self._model.predict((S - self._mean) / self._std), dtype=np.int64)

    def predict(self, clips: Sequence[npt.ArrayLike]) -> IntArray:
        """The label of each whole clip (its last ``window`` frames when set)."""
        w = self.window
        return self._classify(np.stack([window_statistics(np.asarray(X)[-w:] if w else X) for X in clips]))

    def predict_prefixes(self, X: npt.ArrayLike) -> IntArray:
        """At every frame k, the label predicted from the prefix seen so far, shape (T,)."""
        return self._classify(prefix_statistics(X, self.window))


#: The baselines by the name reports use.
BASELINES = ("nearest_neighbour", "window_logistic")


def make_baseline(name: str) -> NearestNeighbour | WindowLogistic:
    """A fresh baseline by name (:data:`BASELINES`)."""
    if name == "nearest_neighbour":
        return NearestNeighbour()
    if name == "window_logistic":
        return WindowLogistic()
    raise ConfigError(f"unknown baseline {name!r}; allowed: {', '.join(BASELINES)}")

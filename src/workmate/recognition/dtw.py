"""Open-end dynamic time warping (Tormene et al. 2009), batch and incremental.

The query is the observed sequence (one element per frame), the reference a plan's action sequence. Open end:
the query is matched against every prefix ``R[:j+1]`` of the reference and the best prefix wins,
``D_OE(A, R) = min_j D_DTW(A, R^j)`` (paper Section III.C).

The cumulative cost matrix ``g`` is built one query row at a time by :func:`dtw_row`; the batch form
:func:`open_end_dtw` folds the same row over the query, and :class:`IncrementalOpenEndDTW` keeps only the last
row, so one new frame costs O(N) per reference. Every array may carry leading batch axes (one per plan, say):
all references are processed in one vectorized call.

Step patterns (names and normalizations as in Giorgino's dtw package, against which the tests check):

``asymmetric``
    ``g[i, j] = d[i, j] + min(g[i-1, j], g[i-1, j-1], g[i-1, j-2])``. The query advances one frame per step,
    the reference 0, 1 or 2. Normalized by the query length ``n``, so with 0/1 costs ``D_OE`` is the share of
    mismatched frames under the best alignment.
``symmetric2``
    ``g[i, j] = min(g[i-1, j-1] + 2 d, g[i-1, j] + d, g[i, j-1] + d)`` with ``d = d[i, j]``; normalized by
    ``n + j + 1`` (query length plus matched reference length).

In both, ``g[0, 0] = d[0, 0]``. Ties between reference positions go to the earliest.
"""

from __future__ import annotations

from enum import Enum
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from workmate.errors import ConfigError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class StepPattern(str, Enum):
    """The step patterns offered for open-end DTW."""

    ASYMMETRIC = "asymmetric"
    SYMMETRIC2 = "symmetric2"

    @classmethod
    def parse(cls, value: StepPattern | str) -> StepPattern:
        try:
            return cls(value)
        except ValueError:
            allowed = ", ".join(p.value for p in cls)
            raise ConfigError(f"unknown step pattern {value!r}; allowed: {allowed}") from None


class OpenEndMatch(NamedTuple):
    """Result of open-end DTW, one entry per reference (leading axes of the input).

    ``distance`` is the cumulative cost at the best reference end ``jmin`` (0-based), ``normalized_distance``
    that cost divided by the pattern's normalization (the quantity minimized over ``j``).
    """

    distance: FloatArray
    normalized_distance: FloatArray
    jmin: IntArray


def dtw_row(prev: FloatArray | None, d: FloatArray, pattern: StepPattern) -> FloatArray:
    """The next row of the cumulative cost matrix.

    ``prev`` is the previous row (None for the first query element), ``d`` the local costs of the new query
    element against every reference element, shape ``(..., N)``. Unreachable cells are ``inf``.
    """
    if prev is None:
        if pattern is StepPattern.ASYMMETRIC:
            # only g[0, 0] is reachable: the query must advance on every step
            g = np.full_like(d, np.inf)
            g[..., 0] = d[..., 0]
            return g
        # symmetric2: g[0, j] = g[0, j-1] + d[0, j] (horizontal steps), a sequential sum
        return np.add.accumulate(d, axis=-1)
    if pattern is StepPattern.ASYMMETRIC:
        # g[i, j] = d[i, j] + min(g[i-1, j], g[i-1, j-1], g[i-1, j-2])
        best = prev.copy()
        np.minimum(best[..., 1:], prev[..., :-1], out=best[..., 1:])
        np.minimum(best[..., 2:], prev[..., :-2], out=best[..., 2:])
        return best + d
    # symmetric2: vertical and diagonal steps first, then the horizontal recursion along j
    g = prev + d
    np.minimum(g[..., 1:], prev[..., :-1] + 2.0 * d[..., 1:], out=g[..., 1:])
    for j in range(1, d.shape[-1]):
        np.minimum(g[..., j], g[..., j - 1] + d[..., j], out=g[..., j])
    return g


def open_end(g: FloatArray, n: int, pattern: StepPattern) -> OpenEndMatch:
    """Open-end result from the last row ``g`` of the cumulative matrix after ``n`` query elements."""
    if n < 1:
        raise ValueError("open-end DTW needs at least one query element")
    if pattern is StepPattern.ASYMMETRIC:
        norm = g / n
    else:
        norm = g / (n + np.arange(g.shape[-1]) + 1)
    jmin = np.argmin(norm, axis=-1)  # first minimum: ties go to the earliest reference position
    take = jmin[..., None]
    return OpenEndMatch(
        distance=np.take_along_axis(g, take, axis=-1)[..., 0],
        normalized_distance=np.take_along_axis(norm, take, axis=-1)[..., 0],
        jmin=jmin.astype(np.int64),
    )


def open_end_dtw(local_cost: npt.ArrayLike, step_pattern: StepPattern | str = "asymmetric") -> OpenEndMatch:
    """Batch open-end DTW of a whole query, from its local cost matrix ``(..., n, N)``.

    Rows are query elements, columns reference elements; leading axes are independent problems.
    """
    pattern = StepPattern.parse(step_pattern)
    c = np.asarray(local_cost, dtype=np.float64)
    if c.ndim < 2 or c.shape[-1] < 1 or c.shape[-2] < 1:
        raise ValueError(f"local cost matrix must have shape (..., n >= 1, N >= 1), got {c.shape}")
    if np.isnan(c).any():
        raise ValueError("local cost matrix contains NaN")
    g: FloatArray | None = None
    for i in range(c.shape[-2]):
        g = dtw_row(g, c[..., i, :], pattern)
    assert g is not None
    return open_end(g, c.shape[-2], pattern)


class IncrementalOpenEndDTW:
    """Open-end DTW that takes one query element at a time and keeps only the last cost row.

    ``shape`` is ``(..., N)``: leading axes are independent references (e.g. one per plan), N the reference
    length (pad shorter references with ``inf`` local costs). Each :meth:`step` costs O(N) per reference.
    """

    def __init__(self, shape: tuple[int, ...], step_pattern: StepPattern | str = "asymmetric") -> None:
        if len(shape) < 1 or shape[-1] < 1:
            raise ValueError(f"shape must end with the reference length N >= 1, got {shape}")
        self.shape = tuple(shape)
        self.pattern = StepPattern.parse(step_pattern)
        self.g: FloatArray | None = None
        self.n = 0

    def reset(self) -> None:
        self.g = None
        self.n = 0

    def step(self, d: npt.ArrayLike) -> OpenEndMatch:
        """Add one query element given its local costs ``d`` of shape ``(..., N)`` against the references."""
        d_arr = np.asarray(d, dtype=np.float64)
        if d_arr.shape != self.shape:
            raise ValueError(f"local cost row must have shape {self.shape}, got {d_arr.shape}")
        if np.isnan(d_arr).any():
            raise ValueError("local cost row contains NaN")
        self.g = dtw_row(self.g, d_arr, self.pattern)
        self.n += 1
        return open_end(self.g, self.n, self.pattern)

"""Open-end DTW against dtw-python (the test oracle), and its properties."""

from __future__ import annotations

import numpy as np
import pytest
from dtw import dtw as dtw_reference
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from workmate.errors import ArrayInputError, ConfigError
from workmate.recognition.dtw import IncrementalOpenEndDTW, open_end_dtw

PATTERNS = ("asymmetric", "symmetric2")


def _random_cost(rng: np.random.Generator, kind: str) -> np.ndarray:
    n, m = int(rng.integers(1, 40)), int(rng.integers(1, 25))
    if kind == "categorical":
        # 0/1 mismatch between integer labels, as for actions with the paper's cost
        q, r = rng.integers(0, 4, n), rng.integers(0, 4, m)
        return (q[:, None] != r[None, :]).astype(float)
    if kind == "partial":
        # motion and object labels: 0 equal, 0.5 when one agrees, 1 otherwise
        qm, qo, rm, ro = rng.integers(0, 3, n), rng.integers(0, 3, n), rng.integers(0, 3, m), rng.integers(0, 3, m)
        same_m, same_o = qm[:, None] == rm[None, :], qo[:, None] == ro[None, :]
        return np.where(same_m & same_o, 0.0, np.where(same_m | same_o, 0.5, 1.0))
    # real-valued: Euclidean distances between random 3-D points
    q, r = rng.normal(size=(n, 3)), rng.normal(size=(m, 3))
    return np.linalg.norm(q[:, None, :] - r[None, :, :], axis=-1)


@pytest.mark.parametrize("kind", ["categorical", "partial", "real"])
@pytest.mark.parametrize("pattern", PATTERNS)
def test_batch_and_incremental_agree_exactly_with_dtw_python(kind: str, pattern: str) -> None:
    rng = np.random.default_rng(["categorical", "partial", "real"].index(kind) * 10 + PATTERNS.index(pattern))
    cases = 0
    for _ in range(100):  # 3 kinds x 2 patterns x 100 = 600 random cases
        c = _random_cost(rng, kind)
        ref = dtw_reference(c, step_pattern=pattern, open_end=True, distance_only=True)
        batch = open_end_dtw(c, pattern)
        assert batch.distance == ref.distance
        assert batch.normalized_distance == ref.normalizedDistance
        assert batch.jmin == ref.jmin
        inc = IncrementalOpenEndDTW((c.shape[1],), pattern)
        for i, row in enumerate(c):
            m = inc.step(row)
            if i in (0, len(c) // 2):  # prefixes of the query are queries too
                pre = dtw_reference(c[: i + 1], step_pattern=pattern, open_end=True, distance_only=True)
                assert (m.distance, m.normalized_distance, m.jmin) == (
                    pre.distance,
                    pre.normalizedDistance,
                    pre.jmin,
                )
        assert (m.distance, m.normalized_distance, m.jmin) == (ref.distance, ref.normalizedDistance, ref.jmin)
        cases += 1
    assert cases == 100


@pytest.mark.parametrize("pattern", PATTERNS)
def test_vectorized_over_references_equals_one_at_a_time(pattern: str) -> None:
    rng = np.random.default_rng(7)
    c = rng.random((5, 30, 12))  # 5 references of length 12, a query of 30
    together = open_end_dtw(c, pattern)
    for g in range(5):
        alone = open_end_dtw(c[g], pattern)
        assert together.distance[g] == alone.distance
        assert together.jmin[g] == alone.jmin


@settings(max_examples=200, deadline=None)
@given(
    c=arrays(np.float64, st.tuples(st.integers(1, 15), st.integers(1, 15)), elements=st.floats(0, 10)),
    pattern=st.sampled_from(PATTERNS),
)
def test_open_end_is_never_worse_than_closed_end(c: np.ndarray, pattern: str) -> None:
    n, m = c.shape
    oe = open_end_dtw(c, pattern)
    inc = IncrementalOpenEndDTW((m,), pattern)
    for row in c:
        inc.step(row)
    assert inc.g is not None
    closed = inc.g[-1] / (n if pattern == "asymmetric" else n + m)
    if np.isfinite(closed):
        assert oe.normalized_distance <= closed + 1e-12
    assert np.isfinite(oe.normalized_distance)  # the open end can always stop at some reachable j
    assert 0 <= oe.jmin < m


def test_exact_prefix_match_has_zero_distance_at_its_end() -> None:
    ref = np.array([0, 1, 2, 3, 4])
    query = np.array([0, 0, 1, 1, 1, 2, 2])  # a slowed-down copy of the first three reference elements
    c = (query[:, None] != ref[None, :]).astype(float)
    for pattern in PATTERNS:
        m = open_end_dtw(c, pattern)
        assert m.distance == 0.0
        assert m.jmin == 2


def test_asymmetric_distance_is_the_share_of_mismatched_frames() -> None:
    ref = np.array([0, 1, 2])
    query = np.array([0, 0, 5, 1, 1, 5, 2, 2])  # two frames match nothing
    c = (query[:, None] != ref[None, :]).astype(float)
    m = open_end_dtw(c, "asymmetric")
    assert m.normalized_distance == pytest.approx(2 / 8)


def test_bad_inputs_are_rejected_clearly() -> None:
    with pytest.raises(ConfigError, match="allowed: asymmetric, symmetric2"):
        open_end_dtw(np.zeros((2, 2)), "symmetric1")
    with pytest.raises(ArrayInputError, match="shape"):
        open_end_dtw(np.zeros(3))
    with pytest.raises(ArrayInputError, match="NaN"):
        open_end_dtw(np.array([[0.0, np.nan]]))
    inc = IncrementalOpenEndDTW((2, 4))
    with pytest.raises(ArrayInputError, match=r"shape \(2, 4\)"):
        inc.step(np.zeros(4))
    with pytest.raises(ArrayInputError, match="NaN"):
        inc.step(np.full((2, 4), np.nan))
    assert inc.n == 0  # a rejected row leaves the state untouched


def test_reset_starts_a_new_query() -> None:
    rng = np.random.default_rng(3)
    c = rng.random((6, 4))
    inc = IncrementalOpenEndDTW((4,), "symmetric2")
    for row in rng.random((9, 4)):
        inc.step(row)
    inc.reset()
    for row in c:
        m = inc.step(row)
    assert m.distance == open_end_dtw(c, "symmetric2").distance

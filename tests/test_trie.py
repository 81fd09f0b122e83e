"""The prefix-trie engine of open-end DTW against the dense numpy reference implementation: equal bit for bit."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workmate.errors import ArrayInputError, ConfigError
from workmate.recognition.dtw import IncrementalOpenEndDTW
from workmate.recognition.plan_inference import PlanInference, PlanInferenceConfig
from workmate.recognition.trie import TrieOpenEndDTW, library_trie
from workmate.task import Task, load_task
from workmate.task.loader import task_from_dict
from workmate.task.plans import trie_size

MOTIONS = ["fetching", "receiving", "screwing"]


@st.composite
def tasks(draw: Any) -> Task:
    """1-5 subtasks of 1-3 steps drawn from few actions (so different subtasks can begin alike), random
    precedence (forward edges only: no cycle), random durations."""
    n = draw(st.integers(1, 5))
    objects = [f"o{i}" for i in range(draw(st.integers(1, 3)))]
    actions = {
        f"{m}_{o}": {"motion": m, "object": o, "duration": draw(st.sampled_from([0.1, 0.25, 0.5, 1.0]))}
        for m in MOTIONS
        for o in objects
    }
    names = sorted(actions)
    subtasks = {f"s{i}": {"steps": draw(st.lists(st.sampled_from(names), min_size=1, max_size=3))} for i in range(n)}
    used = {a for s in subtasks.values() for a in s["steps"]}
    actions = {k: v for k, v in actions.items() if k in used}
    motions = sorted({v["motion"] for v in actions.values()})
    objects = sorted({v["object"] for v in actions.values()})
    edges = [(f"s{a}", f"s{b}") for a in range(n) for b in range(a + 1, n) if draw(st.integers(0, 3)) == 0]
    doc = {"name": "random", "motions": motions, "objects": objects, "actions": actions, "subtasks": subtasks}
    if edges:
        doc["precedence"] = [list(e) for e in edges]
    return task_from_dict(doc)


def _same(a: Any, b: Any) -> bool:
    return bool(
        np.array_equal(a.posterior, b.posterior)
        and np.array_equal(a.distance, b.distance)
        and np.array_equal(a.position, b.position)
        and a.corrected_action == b.corrected_action
        and a.log_evidence == b.log_evidence
        and (a.best, a.second) == (b.best, b.second)
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    task=tasks(),
    rate=st.sampled_from([None, 4.0, 10.0]),
    pattern=st.sampled_from(["asymmetric", "symmetric2"]),
    partial=st.sampled_from([1.0, 0.5, 0.0]),
    seed=st.integers(0, 2**16),
)
def test_the_trie_engine_equals_the_dense_one_bit_for_bit(
    task: Task, rate: float | None, pattern: str, partial: float, seed: int
) -> None:
    """Every estimate (posterior, distances, positions, corrected action, evidence, best two) is identical, with
    plain and expected costs, unknown motions or objects (-1), and after a reset."""
    cfg = PlanInferenceConfig(reference_rate_hz=rate, step_pattern=pattern, partial_cost=partial)
    trie, dense = (
        PlanInference(task, cfg),
        PlanInference(task, PlanInferenceConfig(**{**cfg.__dict__, "engine": "dense"})),
    )
    rng = np.random.default_rng(seed)
    n_m, n_o = len(task.motions), len(task.objects)
    for _ in range(2):  # a second run after a reset
        for _k in range(int(rng.integers(1, 60))):
            code = (int(rng.integers(-1, n_m)), int(rng.integers(-1, n_o)))
            post = None
            if rng.random() < 0.3:
                post = rng.random(n_o) * (rng.random(n_o) < 0.7) + 1e-3
            assert _same(trie.step_code(code, post), dense.step_code(code, post))
        trie.reset()
        dense.reset()


@settings(max_examples=40, deadline=None)
@given(task=tasks(), rate=st.sampled_from([None, 10.0]), pattern=st.sampled_from(["asymmetric", "symmetric2"]),
       seed=st.integers(0, 2**16))  # fmt: skip
def test_raw_costs_with_ties_and_inf_match_the_dense_rows(
    task: Task, rate: float | None, pattern: str, seed: int
) -> None:
    """Per-code costs drawn from {0, 1, 2, inf} (many ties, unreachable cells): the trie's distances, open-end
    positions and every plan's whole last row equal :class:`IncrementalOpenEndDTW` on the dense cost rows."""
    t = library_trie(task.library, rate)
    ref = task.library.reference(rate)
    code_of = {tuple(c): i for i, c in enumerate(t.codes.tolist())}
    cell_code = np.full(ref.motion.shape, -1)
    for g in range(ref.motion.shape[0]):
        for j in range(int(ref.lengths[g])):
            cell_code[g, j] = code_of[(int(ref.motion[g, j]), int(ref.object[g, j]))]
    ours, dense = TrieOpenEndDTW(t, pattern), IncrementalOpenEndDTW(ref.motion.shape, pattern)
    rng = np.random.default_rng(seed)
    for _ in range(int(rng.integers(1, 40))):
        cost = rng.choice([0.0, 1.0, 2.0, np.inf], size=len(t.codes), p=[0.4, 0.3, 0.2, 0.1])
        row = np.where(cell_code >= 0, cost[np.maximum(cell_code, 0)], np.inf)
        a, b = ours.step(cost), dense.step(row)
        assert np.array_equal(a.distance, b.distance) and np.array_equal(a.normalized_distance, b.normalized_distance)
        assert np.array_equal(a.jmin, b.jmin)
        g_dense = dense.g
        assert g_dense is not None
        for g in range(t.n_plans):
            assert np.array_equal(ours.g_of(g), g_dense[g, : int(ref.lengths[g])])


def test_step_returns_copies_and_step_trusted_the_engines_own_outputs() -> None:
    """step's match is the caller's to keep; step_trusted's (the path plan inference takes, no copies) is the
    engine's outputs, the same arrays at every step, overwritten by the next one."""
    t = library_trie(load_task("desktop_assembly").library)
    a, b = TrieOpenEndDTW(t), TrieOpenEndDTW(t)
    rng = np.random.default_rng(3)
    costs = [rng.random(len(t.codes)) for _ in range(5)]
    kept = [a.step(c) for c in costs]
    views = [b.step_trusted(c) for c in costs[:-1]]
    last = b.step_trusted(costs[-1])
    assert all(v is last for v in views)  # one match of views, made once
    for field in range(3):
        assert np.array_equal(last[field], kept[-1][field])
        assert not np.shares_memory(kept[-1][field], kept[-2][field])
    assert not np.array_equal(kept[0].distance, kept[-1].distance)  # copies keep their step's values


@settings(max_examples=40, deadline=None)
@given(task=tasks(), rate=st.sampled_from([None, 10.0]))
def test_the_trie_holds_each_plans_reference_and_its_size_is_counted(task: Task, rate: float | None) -> None:
    t = library_trie(task.library, rate)
    ref = task.library.reference(rate)
    assert tuple(trie_size(task, rate)) == (t.n_chunks, t.n_nodes)
    assert t.n_nodes <= ref.motion.size and t.n_plans == len(task.plans)
    elem_of_node = np.empty(t.n_nodes, dtype=np.int64)
    for c in range(t.n_chunks):
        n = int(t.sub_len[t.sub[c]])
        elem_of_node[t.start[c] : t.start[c] + n] = t.sub_off[t.sub[c]] + np.arange(n)
    index = {s.name: i for i, s in enumerate(task.subtasks)}
    for g, plan in enumerate(task.plans):
        path = t.path(g)
        n = int(ref.lengths[g])
        assert path.size == n == int(t.lengths[g])
        codes = t.codes[t.elem_code[elem_of_node[path]]]
        assert np.array_equal(codes[:, 0], ref.motion[g, :n]) and np.array_equal(codes[:, 1], ref.object[g, :n])
        assert t.subtasks_of(g) == tuple(index[s] for s in plan.subtasks)


def test_the_desktop_trie_shares_the_first_subtask() -> None:
    """6 plans of 3 subtasks: 3 + 6 + 6 chunks of 3 actions (45 nodes, not 54 cells)."""
    t = library_trie(load_task("desktop_assembly").library)
    assert (t.n_chunks, t.n_nodes, t.n_plans) == (15, 45, 6)
    assert np.array_equal(t.path(0)[:3], t.path(1)[:3]) and t.path(0)[3] != t.path(1)[3]


def test_bad_cost_rows_and_engines_are_refused() -> None:
    t = library_trie(load_task("desktop_assembly").library)
    dtw = TrieOpenEndDTW(t)
    with pytest.raises(ArrayInputError, match="shape"):
        dtw.step(np.zeros(len(t.codes) + 1))
    with pytest.raises(ArrayInputError, match="NaN"):
        dtw.step(np.full(len(t.codes), np.nan))
    with pytest.raises(ConfigError, match="engine must be one of trie, dense"):
        PlanInferenceConfig(engine="gpu")  # type: ignore[arg-type]

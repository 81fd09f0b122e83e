"""Recognition over the lattice of done-subtask sets: exact against the trie where both run, and the same best
next robot action as the exact posterior on nearly every frame."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workmate.errors import ConfigError, UnknownActionError
from workmate.recognition.lattice import LatticeInference, ReferenceLattice
from workmate.recognition.plan_inference import PlanInference, PlanInferenceConfig
from workmate.task import Task, load_task
from workmate.task.loader import task_from_dict

MOTIONS = ["fetching", "receiving", "screwing"]


def assembly_doc(n: int, objects: int | None = None, precedence: list[list[str]] | None = None) -> dict[str, Any]:
    """``n`` subtasks of three steps (fetch a part, receive a tool the robot brings, screw); parts and tools
    shared when ``objects`` is smaller than ``n`` (so subtasks look alike)."""
    k = n if objects is None else objects
    actions: dict[str, dict[str, Any]] = {}
    for i in range(k):
        actions[f"fetch_{i}"] = {"motion": "fetching", "object": f"part_{i}", "duration": 1.0}
        actions[f"receive_{i}"] = {"motion": "receiving", "object": f"tool_{i}", "duration": 0.5}
        actions[f"screw_{i}"] = {"motion": "screwing", "object": f"part_{i}", "duration": 2.0}
    doc: dict[str, Any] = {
        "name": f"assembly_{n}",
        "motions": MOTIONS,
        "objects": [f"part_{i}" for i in range(k)] + [f"tool_{i}" for i in range(k)],
        "actions": actions,
        "robot_actions": {f"bring_{i}": {"motion": "delivering", "object": f"tool_{i}"} for i in range(k)},
        "subtasks": {
            f"s{i}": {
                "steps": [f"fetch_{i % k}", {"action": f"receive_{i % k}", "needs": f"bring_{i % k}"}, f"screw_{i % k}"]
            }  # fmt: skip
            for i in range(n)
        },
        "max_plans": max(100_000, math.factorial(n)),
    }
    if precedence:
        doc["precedence"] = precedence
    return doc


@st.composite
def tasks(draw: Any) -> Task:
    """2-5 subtasks of 1-3 steps from a small pool of actions, some needing a robot action, random precedence."""
    n = draw(st.integers(2, 5))
    objects = ["o0", "o1"]
    pool = [f"{m}_{o}" for m in MOTIONS for o in objects]
    robot = {"r0": {"motion": "delivering", "object": "o0"}, "r1": {"motion": "delivering", "object": "o1"}}
    subtasks = {}
    for i in range(n):
        steps: list[Any] = []
        for name in draw(st.lists(st.sampled_from(pool), min_size=1, max_size=3)):
            need = draw(st.sampled_from([None, None, "r0", "r1"]))
            steps.append(name if need is None else {"action": name, "needs": need})
        subtasks[f"s{i}"] = {"steps": steps}
    used = {s if isinstance(s, str) else s["action"] for sub in subtasks.values() for s in sub["steps"]}
    needed = {s["needs"] for sub in subtasks.values() for s in sub["steps"] if isinstance(s, dict)}
    doc: dict[str, Any] = {
        "name": "random",
        "motions": sorted({a.split("_")[0] for a in used}),
        "objects": objects,
        "actions": {a: {"motion": a.split("_")[0], "object": a.split("_")[1], "duration": 0.3} for a in used},
        "robot_actions": {r: v for r, v in robot.items() if r in needed},
        "subtasks": subtasks,
    }
    edges = [[f"s{a}", f"s{b}"] for a in range(n) for b in range(a + 1, n) if draw(st.integers(0, 3)) == 0]
    if edges:
        doc["precedence"] = edges
    return task_from_dict(doc)


def _min_over_plans(task: Task, pi: PlanInference, lat: ReferenceLattice, chunk: int) -> np.ndarray:
    """The least trie cost over the plans whose order puts the chunk's done set first and then its subtask."""
    trie, index = pi._trie, {s.name: i for i, s in enumerate(task.subtasks)}
    assert trie is not None
    done, sub = int(lat.done[chunk]), int(lat.sub[chunk])
    d0, n = int(lat.depth[chunk]), int(lat.sub_len[sub])
    rows = []
    for g, plan in enumerate(task.plans):
        order = [index[x] for x in plan.subtasks]
        k = order.index(sub)
        if sum(1 << r for r in order[:k]) == done:
            rows.append(trie.g_of(g)[d0 : d0 + n])
    assert rows, "every lattice chunk lies on some plan"
    return np.min(rows, axis=0)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(task=tasks(), rate=st.sampled_from([None, 10.0]), pattern=st.sampled_from(["asymmetric", "symmetric2"]),
       seed=st.integers(0, 2**16))  # fmt: skip
def test_every_lattice_node_costs_the_least_over_the_plans_through_it(
    task: Task, rate: float | None, pattern: str, seed: int
) -> None:
    """Min-plus: a node's cumulative cost is the minimum of the trie's over every order of its done set, bit for
    bit, frame after frame (plain and expected costs, unknown motions and objects)."""
    lat = ReferenceLattice.build(task, rate)
    li = LatticeInference(lat, step_pattern=pattern)
    pi = PlanInference(task, PlanInferenceConfig(reference_rate_hz=rate, step_pattern=pattern))
    rng = np.random.default_rng(seed)
    n_m, n_o = len(task.motions), len(task.objects)
    for _ in range(int(rng.integers(1, 25))):
        code = (int(rng.integers(-1, n_m)), int(rng.integers(-1, n_o)))
        post = rng.random(n_o) + 1e-3 if rng.random() < 0.3 else None
        li.step_code(code, post)
        pi.step_code(code, post)
        for c in range(lat.n_chunks):
            assert np.array_equal(li.g_of(c), _min_over_plans(task, pi, lat, c))


def _stream(task: Task, frames: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """Plans performed back to back, each action held 30-90 frames, 30 % of the frames another motion (as the
    benchmark's streams)."""
    out: list[tuple[int, int]] = []
    while len(out) < frames:
        plan = task.plans[int(rng.integers(len(task.plans)))]
        for name in plan.human_actions:
            m, o = task.encode(name)
            for _ in range(int(rng.integers(30, 91))):
                out.append((int(rng.integers(len(task.motions))) if rng.random() < 0.3 else m, o))
    return out[:frames]


@pytest.mark.parametrize(
    ("doc", "rate"),
    [
        (None, None),  # the desktop assembly, the paper's reference
        (None, 10.0),
        (assembly_doc(5), None),  # many plans tie with the paper's reference: the ties must go the same way
        (assembly_doc(5), 10.0),
        (assembly_doc(6, objects=3), 10.0),  # subtasks that look alike two by two
        (assembly_doc(6, precedence=[["s0", "s1"], ["s2", "s3"]]), None),
        (assembly_doc(7), None),
    ],
)
def test_the_best_next_robot_action_agrees_with_the_exact_posterior(
    doc: dict[str, Any] | None, rate: float | None
) -> None:
    """On at least 99 % of 2,000 frames (the issue's bar), the lattice's best next robot action is the exact
    posterior's best plan's (robot actions done left aside), with either reference. With the paper's, many plans
    tie exactly (skipping a subtask costs the alignment nothing more); the lattice's path orders send each tie to
    the exact posterior's lowest-index plan (without them: 86-98 % on some streams of 5-7 subtasks)."""
    task = load_task("desktop_assembly") if doc is None else task_from_dict(doc)
    li = LatticeInference(ReferenceLattice.build(task, rate))
    pi = PlanInference(task, PlanInferenceConfig(reference_rate_hz=rate))
    agree = 0
    stream = _stream(task, 2000, np.random.default_rng(8))
    for code in stream:
        le, pe = li.step_code(code), pi.step_code(code)
        agree += le.next_robot_action == task.plans[pe.best].next_robot_action(int(pe.position[pe.best]))
    assert agree >= 0.99 * len(stream), agree


def test_twelve_unordered_subtasks_make_a_small_lattice() -> None:
    """12 x 2^11 = 24,576 chunks where the trie would have 1.3 billion; after one subtask the best node has it done,
    and the candidates are the next subtasks' tools."""
    task = task_from_dict(assembly_doc(12) | {"max_plans": 10**9, "max_reference_cells": 10**11})
    lat = ReferenceLattice.build(task, 10.0)
    assert lat.n_chunks == 12 * 2**11 and lat.n_nodes == 12 * 2**11 * 35
    li = LatticeInference(lat)
    est = None
    for name in ("fetch_3", "receive_3", "screw_3", "fetch_7"):
        m, o = task.encode(name)
        for _ in range(20):
            est = li.step_code((m, o))
    assert est is not None
    assert est.done == ("s3",) and est.subtask == "s7" and est.next_robot_action == "bring_7"
    actions = [a for a, _, _ in est.candidates]
    assert actions[0] == "bring_7" and len(actions) == len(set(actions))
    assert abs(sum(c for _, _, c in est.candidates) - 1.0) < 1e-9
    assert [d for _, d, _ in est.candidates] == sorted(d for _, d, _ in est.candidates)


def test_bad_inputs_are_refused() -> None:
    task = task_from_dict(assembly_doc(12) | {"max_plans": 10**9, "max_reference_cells": 10**11})
    with pytest.raises(ConfigError, match="more than 1,000 chunks.*precedence"):
        ReferenceLattice.build(task, None, max_chunks=1000)
    li = LatticeInference(ReferenceLattice.build(load_task("desktop_assembly")))
    with pytest.raises(UnknownActionError, match="outside task"):
        li.step_code((99, 0))
    with pytest.raises(ConfigError, match="object_posterior"):
        li.step_code((0, 0), np.full(3, np.nan))
    with pytest.raises(ConfigError, match="partial_cost"):
        LatticeInference(li.lattice, partial_cost=2.0)


def _next_action_posterior(task: Task, est: Any, slots: tuple[str | None, ...]) -> np.ndarray:
    """The exact posterior's mass on each next robot action (the plans' next from their matched step)."""
    out = np.zeros(len(slots))
    for g, p in enumerate(est.posterior):
        if p > 1e-12:
            out[slots.index(task.plans[g].next_robot_action(int(est.position[g])))] += p
    return out


@pytest.mark.parametrize(
    ("doc", "rate", "bar"),
    [
        (None, None, 0.9),
        (None, 10.0, 0.99),
        (assembly_doc(5), None, 0.9),
        (assembly_doc(5), 10.0, 0.99),
        (assembly_doc(6, precedence=[["s0", "s1"], ["s2", "s3"]]), None, 0.9),
    ],
)
def test_the_plausible_candidates_are_the_exact_posteriors(
    doc: dict[str, Any] | None, rate: float | None, bar: float
) -> None:
    """The next robot actions the planner finds plausible (confidence >= 0.05) are those the exact posterior gives
    at least 0.05 (summed over the plans that need each next) on nearly every frame: measured 95-98 % with the
    paper's reference (whose ties make the max-product confidence differ from the sum), 100 % at 10 Hz."""
    task = load_task("desktop_assembly") if doc is None else task_from_dict(doc)
    li = LatticeInference(ReferenceLattice.build(task, rate))
    pi = PlanInference(task, PlanInferenceConfig(reference_rate_hz=rate))
    slots = (*task.robot_actions, None)
    same = 0
    stream = _stream(task, 1500, np.random.default_rng(3))
    for code in stream:
        le, pe = li.step_code(code), pi.step_code(code)
        exact = _next_action_posterior(task, pe, slots)
        same += set(np.flatnonzero(exact >= 0.05)) == set(np.flatnonzero(le.posterior >= 0.05))
    assert same >= bar * len(stream), same


def test_an_estimate_is_consistent_with_itself_and_with_the_exact_corrected_action() -> None:
    task = load_task("desktop_assembly")
    li = LatticeInference.for_task(task, PlanInferenceConfig(reference_rate_hz=10.0))
    pi = PlanInference(task, PlanInferenceConfig(reference_rate_hz=10.0))
    slots = li.lattice.slots()
    assert slots == (*task.robot_actions, "no more")
    corrected = evidence = 0
    stream = _stream(task, 1000, np.random.default_rng(5))
    for code in stream:
        est, exact = li.step_code(code), pi.step_code(code)
        corrected += est.corrected_action == exact.corrected_action
        assert abs(est.posterior.sum() - 1.0) < 1e-9 and est.best_probability == est.candidates[0][2]
        assert slots[est.best] == (est.candidates[0][0] or "no more")
        assert [c for _, _, c in est.candidates] == sorted((c for _, _, c in est.candidates), reverse=True)
        assert est.next_robot_action in [a for a, _, _ in est.candidates]
        assert est.corrected_action == task.actions[task.subtask_by_name[est.subtask].steps[est.step].action]
        for (action, _, conf), inside, after in zip(est.candidates, est.inside, est.after, strict=True):
            assert conf == est.posterior[slots.index(action or "no more")]
            if inside:  # the node's subtask needs it next
                assert inside[0] == action
            else:  # some completion after the subtask needs it first
                slot = slots.index(action or "no more")
                assert li.lattice.first_need_counts(after).get(slot if action else -1, 0) > 0
        gap = abs(est.log_evidence - exact.log_evidence)  # the sum over plans, approximated by the candidates'
        assert gap <= math.log(2) + 1e-9
        evidence += gap < 1e-6
        assert est.state.endswith(f"next {est.next_robot_action}")
    assert corrected >= 0.99 * len(stream), corrected
    assert evidence >= 0.8 * len(stream), evidence  # measured: 92 %
    with pytest.raises(ConfigError, match="prior over plans"):
        LatticeInference.for_task(task, PlanInferenceConfig(prior=(1, 1, 1, 1, 1, 1)))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(task=tasks())
def test_completions_are_counted_by_the_robot_action_they_need_first(task: Task) -> None:
    """The weights of the candidates: for every done set, how many completions need each robot action first,
    counted without listing plans, equal the count over the listed plans."""
    lat = ReferenceLattice.build(task)
    index = {s.name: i for i, s in enumerate(task.subtasks)}
    robot = {a: i for i, a in enumerate(lat.robot_actions)}
    completions: dict[int, set[tuple[str, ...]]] = {}  # done set -> the distinct orders of the rest
    for plan in task.plans:
        done = 0
        for k in range(len(plan.subtasks) + 1):
            completions.setdefault(done, set()).add(plan.subtasks[k:])
            if k < len(plan.subtasks):
                done |= 1 << index[plan.subtasks[k]]
    for done, rests in completions.items():
        want: dict[int, int] = {}
        for rest in rests:
            needs = [st.needs for name in rest for st in task.subtask_by_name[name].steps if st.needs]
            first = robot[needs[0]] if needs else -1
            want[first] = want.get(first, 0) + 1
        assert lat.first_need_counts(done) == want

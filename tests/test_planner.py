"""The planner: Algorithm 1 (threshold, best two plans, recover), late commitment (hedge), and the modes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workmate.errors import ConfigError, UnknownActionError
from workmate.planning import Belief, Candidates, Decision, Planner, PlannerConfig
from workmate.recognition.plan_inference import PlanInference
from workmate.task import load_task

DESKTOP = load_task("desktop_assembly")
PLANS = DESKTOP.plans
N = len(PLANS)
ROBOT = ("R1", "R2", "R3")


def belief(probs: dict[int, float], positions: dict[int, int] | None = None) -> Belief:
    """A belief with the given plan probabilities (the rest spread evenly) and positions (default 0)."""
    p = np.zeros(N)
    for g, v in probs.items():
        p[g] = v
    others = [g for g in range(N) if g not in probs]
    p[others] = (1.0 - p.sum()) / len(others)
    order = np.argsort(-p, kind="stable")
    pos = np.zeros(N, dtype=np.int64)
    for g, j in (positions or {}).items():
        pos[g] = j
    return Belief(p, pos, int(order[0]), int(order[1]))


def alg1(**kw: object) -> Planner:
    """The paper's Algorithm 1 (the literal ``>`` test)."""
    return Planner(DESKTOP, PlannerConfig(policy="algorithm1", **kw))  # type: ignore[arg-type]


def is_subsequence(sub: tuple[str, ...], seq: tuple[str, ...]) -> bool:
    it = iter(seq)
    return all(a in it for a in sub)


def check(d: Decision, done: list[str], current: str | None) -> None:
    """Invariants of every decision."""
    assert d.execute == (d.buffer[0] if d.buffer else None)
    assert not set(d.buffer) & set(done)
    assert d.recover == (current is not None and d.execute != current)
    assert d.reason


# -- proposed: above the threshold --------------------------------------------------------------------------
@pytest.mark.parametrize("g", range(N))
@pytest.mark.parametrize("j", [0, 1, 4, 7, 8])
def test_above_threshold_buffer_is_the_best_plans_remaining_actions_in_order(g: int, j: int) -> None:
    d = alg1().step(0.0, belief({g: 0.9}, {g: j}), done=[], current=None)
    needed_from = [k for k, s in enumerate(PLANS[g].steps) if s.needs is not None and k >= j]
    assert d.buffer == tuple(PLANS[g].steps[k].needs for k in needed_from)
    assert d.execute == (d.buffer[0] if d.buffer else None)
    assert not d.recover
    assert f"P({PLANS[g].name})=0.90 > 0.70" in d.reason


def test_threshold_is_strict_as_in_algorithm_1_and_configurable() -> None:
    b = belief({2: 0.70})
    at = alg1().step(0.0, b, done=[], current=None)  # 0.70 is not > 0.70
    assert len(at.buffer) <= 1 and "below threshold" in at.reason
    assert alg1(threshold=0.69).step(0.0, b, done=[], current=None).buffer == PLANS[2].robot_actions
    # an exact tie at 0.50 with threshold 0.50 commits to neither plan
    tie = alg1(threshold=0.5).step(0.0, belief({0: 0.5, 2: 0.5}), done=[], current=None)
    assert tie.execute is None and "P1 wants R1, P3 wants R2: wait" in tie.reason


def test_above_threshold_a_new_head_recovers_even_a_tool_needed_later() -> None:
    # P1 at its start needs R1, R2, R3; the robot is already bringing R2 (started for another plan): Algorithm 1
    # recovers it, since the person needs R1 first
    d = alg1().step(0.0, belief({0: 0.8}), done=[], current="R2")
    assert d.buffer == ("R1", "R2", "R3")
    assert d.execute == "R1" and d.recover
    assert d.reason.endswith("remaining actions of P1")


# -- proposed: below the threshold --------------------------------------------------------------------------
def test_below_threshold_agreeing_plans_give_their_one_common_action() -> None:
    # P1 and P2 both begin with the CPU fan: both next need R1
    d = alg1().step(0.0, belief({0: 0.45, 1: 0.40}), done=[], current=None)
    assert d.buffer == ("R1",) and d.execute == "R1"
    assert "P1 and P2 agree on R1" in d.reason and "P(P1)=0.45" in d.reason and "P(P2)=0.40" in d.reason


def test_below_threshold_disagreeing_plans_wait() -> None:
    # after the CPU fan, P1 goes on with the system fan (R2) and P2 with the cables (R3)
    d = alg1().step(0.0, belief({0: 0.45, 1: 0.40}, {0: 3, 1: 3}), done=["R1"], current=None)
    assert d.buffer == () and d.execute is None and not d.recover
    assert "P1 wants R2, P2 wants R3: wait" in d.reason


def test_below_threshold_without_a_second_plan_waits() -> None:
    p = np.full(N, 0.1)
    p[0] = 0.5
    b = Belief(p, np.zeros(N, dtype=np.int64), 0, None)
    d = alg1().step(0.0, b, done=[], current=None)
    assert d.execute is None and "no second plan" in d.reason
    high = alg1(threshold=0.49).step(0.0, b, done=[], current=None)
    assert high.buffer == PLANS[0].robot_actions


def test_done_actions_never_return() -> None:
    pl = alg1()
    for done in (["R1"], ["R1", "R3"], ["R2", "R1", "R3"]):
        for b in (belief({0: 0.9}), belief({0: 0.45, 1: 0.40}), belief({0: 0.45, 2: 0.40})):
            d = pl.step(0.0, b, done=done, current=None)
            assert not set(d.buffer) & set(done)
            assert d.execute not in done
    # P1 at its start with R1 delivered: P1 still needs R2, R3 only
    assert pl.step(0.0, belief({0: 0.9}), done=["R1"], current=None).buffer == ("R2", "R3")


# -- recover ------------------------------------------------------------------------------------------------
def test_recover_fires_exactly_when_the_head_changes_while_busy() -> None:
    pl = alg1()
    p3 = belief({2: 0.9})  # P3 at its start: R2, R1, R3
    assert not pl.step(0.0, p3, done=[], current=None).recover  # idle: nothing to recover
    assert not pl.step(0.0, p3, done=[], current="R2").recover  # busy with the head
    # busy with a tool the best plan needs only later: the head is another, so recover (Algorithm 1)
    later = pl.step(0.0, p3, done=[], current="R3")
    assert later.buffer == ("R2", "R1", "R3") and later.execute == "R2" and later.recover
    # P1 at H4: R1 (for H2, behind) is no longer needed; the head is R2, so the robot puts R1 back
    d = pl.step(0.0, belief({0: 0.9}, {0: 3}), done=[], current="R1")
    assert d.buffer == ("R2", "R3") and d.execute == "R2" and d.recover
    # nothing left to do while busy: abandon
    d = pl.step(0.0, belief({0: 0.9}, {0: 8}), done=["R1", "R2"], current="R3")
    assert d.buffer == () and d.execute is None and d.recover
    # below the threshold the best two agree on another action than the current one
    d = pl.step(0.0, belief({0: 0.45, 1: 0.40}, {0: 3, 1: 3}), done=["R1"], current="R3")
    assert d.execute == "R3" and not d.recover  # (disagreement: R3 kept, see the next test)
    d = pl.step(0.0, belief({0: 0.45, 1: 0.40}, {0: 1, 1: 1}), done=[], current="R2")
    assert d.execute == "R1" and d.recover


def test_disagreement_while_busy_keeps_current_if_either_plan_needs_it() -> None:
    pl = alg1()
    b = belief({0: 0.45, 1: 0.40}, {0: 3, 1: 3})  # P1 wants R2, P2 wants R3
    keep = pl.step(0.0, b, done=["R1"], current="R3")  # R3 is still in P1's remaining actions
    assert keep.execute == "R3" and keep.buffer == ("R3",) and not keep.recover
    assert "keep R3" in keep.reason
    # P1 at H7 needs nothing more (R3 delivered); P2 at H7 still needs R2 later: kept on the doubt
    b = belief({0: 0.45, 1: 0.40}, {0: 6, 1: 3})
    second = pl.step(0.0, b, done=["R1", "R3"], current="R2")
    assert second.execute == "R2" and not second.recover
    # neither needs it (P2 at its last step): dropped
    b = belief({0: 0.45, 1: 0.40}, {0: 6, 1: 8})
    drop = pl.step(0.0, b, done=["R1", "R3"], current="R2")
    assert drop.execute is None and drop.recover


# -- oracle -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("policy", ["hedge", "algorithm1"])
@pytest.mark.parametrize("g", range(N))
def test_oracle_brings_each_tool_in_order_before_the_step_that_needs_it(g: int, policy: str) -> None:
    pl = Planner(DESKTOP, PlannerConfig(mode="oracle", policy=policy))  # type: ignore[arg-type]
    plan = PLANS[g]
    done: list[str] = []
    delivered_at: dict[str, int] = {}
    current: str | None = None
    for j in range(len(plan.steps)):
        d = pl.step(float(j), Belief.certain(N, g, j), done=done, current=current)
        check(d, done, current)
        assert not d.recover and d.commit
        assert d.reason.startswith("oracle: ")
        current = d.execute
        if current is not None:  # a delivery takes one human step
            done.append(current)
            delivered_at[current] = j
            current = None
    assert tuple(done) == plan.robot_actions
    for k, s in enumerate(plan.steps):
        if s.needs is not None:
            assert delivered_at[s.needs] < k


# -- reactive: the same rules on the plans consistent with the finished actions -------------------------------
@pytest.mark.parametrize("policy", ["hedge", "algorithm1"])
def test_reactive_delivers_r1_only_after_h1_is_finished(policy: str) -> None:
    pl = Planner(DESKTOP, PlannerConfig(mode="reactive", policy=policy))  # type: ignore[arg-type]
    before = pl.step(0.0, None, done=[], current=None, finished_human=[])
    assert before.execute is None and before.buffer == ()  # no subtask under way: nothing known to do
    after = pl.step(1.0, None, done=[], current=None, finished_human=["H1"])
    assert after.execute == "R1" and after.commit and not after.recover
    assert after.reason.startswith("reactive: H1 finished; ")


@pytest.mark.parametrize("policy", ["hedge", "algorithm1"])
@pytest.mark.parametrize("g", range(N))
def test_reactive_never_brings_a_tool_for_an_unstarted_subtask(g: int, policy: str) -> None:
    pl = Planner(DESKTOP, PlannerConfig(mode="reactive", policy=policy))  # type: ignore[arg-type]
    plan = PLANS[g]
    bounds = np.cumsum([0] + [len(DESKTOP.subtask_by_name[s].steps) for s in plan.subtasks])
    done: list[str] = []
    for n in range(len(plan.steps) + 1):
        d = pl.step(float(n), None, done=done, current=None, finished_human=plan.human_actions[:n])
        check(d, done, None)
        if d.execute is not None:
            # the tool is the next one the plan needs, within the subtask at n, and that subtask has a finished
            # step or is the only one left
            k = int(np.searchsorted(bounds, n, side="right"))  # the subtask at n ends at bounds[k]
            assert d.execute == plan.robot_actions_from(n, done)[0] and d.commit
            assert d.execute in {s.needs for s in plan.steps[n : bounds[k]]}
            assert n not in bounds or k == len(plan.subtasks)
            done.append(d.execute)
        elif n < len(plan.steps):
            assert plan.steps[n].needs is None or plan.steps[n].needs in done
    assert tuple(done) == plan.robot_actions


def test_reactive_ignores_the_belief() -> None:
    pl = Planner(DESKTOP, PlannerConfig(mode="reactive"))
    sure_p3 = Belief.certain(N, 2, 0)  # would make the proposed robot bring R2 at once
    assert pl.step(0.0, sure_p3, done=[], current=None, finished_human=[]).execute is None
    assert pl.step(0.0, sure_p3, done=[], current=None, finished_human=["H1"]).execute == "R1"


def test_consistent_belief_is_uniform_over_the_plans_that_begin_so() -> None:
    b = Belief.consistent(PLANS, ["H1", "H2", "H3"])
    assert b is not None and set(np.flatnonzero(b.posterior)) == {0, 1}
    np.testing.assert_allclose(b.posterior[[0, 1]], 0.5)
    assert b.position[0] == b.position[1] == 3
    now = Belief.consistent(PLANS, ["H1", "H2"], step=1)  # doing H2 now
    assert now is not None and now.position[0] == 1
    assert Belief.consistent(PLANS, ["H2"]) is None
    whole = Belief.consistent(PLANS, PLANS[4].human_actions)
    assert whole is not None and whole.best == 4 and whole.second is None and whole.position[4] == 8


def test_reactive_waits_when_the_finished_actions_match_no_plan() -> None:
    d = Planner(DESKTOP, PlannerConfig(mode="reactive")).step(0.0, None, done=[], current=None, finished_human=["H2"])
    assert d.execute is None and "match no plan" in d.reason


# -- late commitment (hedge) ------------------------------------------------------------------------------------
def test_hedge_holds_the_tool_both_plausible_plans_still_need_at_a_subtask_boundary() -> None:
    # after the CPU fan, P1 goes on with the system fan (R2) and P2 with the cables (R3): both still need both
    pl = Planner(DESKTOP)
    d = pl.step(0.0, belief({0: 0.5, 1: 0.46}, {0: 3, 1: 3}), done=["R1"], current=None)
    assert d.execute == "R2" and not d.commit and "all still need R2" in d.reason  # P1's next is likelier
    d = pl.step(0.0, belief({0: 0.46, 1: 0.5}, {0: 3, 1: 3}), done=["R1"], current=None)
    assert d.execute == "R3" and not d.commit
    # holding R3, the plans still disagree: keep it; once P1 wins, swap (recover) for R2, committed
    keep = pl.step(0.0, belief({0: 0.5, 1: 0.46}, {0: 3, 1: 3}), done=["R1"], current="R3")
    assert keep.execute == "R3" and not keep.recover and not keep.commit
    swap = pl.step(0.0, belief({0: 0.97, 1: 0.006}, {0: 3, 1: 3}), done=["R1"], current="R3")
    assert swap.execute == "R2" and swap.recover and swap.commit


def test_hedge_commits_only_when_every_plausible_plan_needs_the_tool_next() -> None:
    pl = Planner(DESKTOP)
    # P1 at 0.9 (Algorithm 1 would commit to R2) but P2 at 0.08 wants R3 next: held, not carried
    b = belief({0: 0.9, 1: 0.08}, {0: 3, 1: 3})
    d = pl.step(0.0, b, done=["R1"], current=None)
    assert d.execute == "R2" and not d.commit
    assert alg1().step(0.0, b, done=["R1"], current=None).commit
    # below the plausibility floor P2 no longer counts
    d = Planner(DESKTOP, PlannerConfig(plausible=0.1)).step(0.0, b, done=["R1"], current=None)
    assert d.execute == "R2" and d.commit


def test_hedge_waits_only_when_no_tool_is_needed_by_every_plausible_plan() -> None:
    # P1 at its last step (nothing left) and P3 at its first (R2 left, R1 and R3 delivered): no common tool
    d = Planner(DESKTOP).step(0.0, belief({0: 0.5, 2: 0.46}, {0: 8, 2: 0}), done=["R1", "R3"], current=None)
    assert d.execute is None and "no tool all still need: wait" in d.reason
    held = Planner(DESKTOP).step(0.0, belief({0: 0.5, 2: 0.46}, {0: 8, 2: 0}), done=["R1", "R3"], current="R2")
    assert held.execute == "R2" and not held.commit and not held.recover  # a plausible plan still needs it


# -- properties ---------------------------------------------------------------------------------------------
@st.composite
def situations(draw: st.DrawFn) -> tuple[Belief, list[str], str | None, float]:
    """A random plan belief (its best two by probability), the robot actions done, the one under way (not done)
    and Algorithm 1's threshold."""
    weights = draw(st.lists(st.floats(0.0, 1.0), min_size=N, max_size=N).filter(lambda w: sum(w) > 1e-3))
    positions = draw(st.lists(st.integers(0, 8), min_size=N, max_size=N))
    done = draw(st.lists(st.sampled_from(ROBOT), unique=True, max_size=3))
    current = draw(st.one_of(st.none(), st.sampled_from(ROBOT)))
    p = np.array(weights) / sum(weights)
    order = np.argsort(-p, kind="stable")
    b = Belief(p, np.array(positions), int(order[0]), int(order[1]))
    return b, done, None if current in done else current, draw(st.floats(0.05, 1.0))


@settings(max_examples=300, deadline=None)
@given(situation=situations())
def test_any_decision_is_consistent(situation: tuple[Belief, list[str], str | None, float]) -> None:
    b, done, current, threshold = situation
    p = b.posterior
    d = alg1(threshold=threshold).step(0.0, b, done=done, current=current)
    check(d, done, current)
    assert d.execute is None or d.execute in d.buffer
    assert d.execute not in done
    assert any(is_subsequence(d.buffer, plan.robot_actions) for plan in PLANS)
    assert d.buffer == alg1(threshold=threshold).step(0.0, b, done=done, current=current).buffer
    # late commitment: a committed tool is the next robot action of every plausible plan; a held one is needed by
    # every plausible plan (or, kept, by one of them)
    h = Planner(DESKTOP).step(0.0, b, done=done, current=current)
    check(h, done, current)
    plausible = [g for g in range(N) if p[g] >= min(0.05, p.max())]
    rest = [PLANS[g].robot_actions_from(int(b.position[g]), done) for g in plausible]
    if h.execute is not None and h.commit:
        assert all(r[:1] == (h.execute,) for r in rest)
    elif h.execute is not None:
        assert any(h.execute in r for r in rest)


def as_candidates(b: Belief) -> Candidates:
    """The belief's plans as hypotheses, best first (as the lattice gives them): each its name, probability and
    the robot actions it needs from its matched step on."""
    order = [b.best] + ([b.second] if b.second is not None else [])
    order += [g for g in np.argsort(-b.posterior, kind="stable") if g not in order]
    rests = tuple(PLANS[g].robot_actions_from(int(b.position[g])) for g in order)
    return Candidates(tuple(PLANS[g].name for g in order), b.posterior[order], rests)


@settings(max_examples=300)
@given(situation=situations())
def test_candidates_decide_as_the_plans_they_stand_for(situation: tuple[Belief, list[str], str | None, float]) -> None:
    """Both rules run on Candidates as on the plans of a Belief: told the same hypotheses (each plan's
    probability and remaining robot actions), the planner of a lattice task decides the same."""
    b, done, current, threshold = situation
    lattice_task = dataclasses.replace(DESKTOP, inference="lattice")
    for config in (PlannerConfig(), PlannerConfig(policy="algorithm1", threshold=threshold)):
        want = Planner(DESKTOP, config).step(0.0, b, done=done, current=current)
        got = Planner(lattice_task, config).step(0.0, as_candidates(b), done=done, current=current)
        assert (got.buffer, got.execute, got.recover, got.commit) == (want.buffer, want.execute, want.recover,
                                                                       want.commit)  # fmt: skip


def test_candidates_of_a_plan_are_the_oracle_of_a_lattice_task() -> None:
    lattice_task = dataclasses.replace(DESKTOP, inference="lattice")
    for plan in PLANS:
        for j in range(len(plan.steps)):
            for done in ((), plan.robot_actions[:1]):
                want = Planner(DESKTOP, PlannerConfig(mode="oracle")).step(
                    0.0, Belief.certain(N, plan.index, j), done=done, current=None
                )
                got = Planner(lattice_task, PlannerConfig(mode="oracle")).step(
                    0.0, Candidates.of_plan(plan, j), done=done, current=None
                )
                assert (got.buffer, got.commit) == (want.buffer, want.commit)


def test_a_lattice_task_is_told_candidates_and_has_no_reactive_mode() -> None:
    lattice_task = dataclasses.replace(DESKTOP, inference="lattice")
    with pytest.raises(ConfigError, match="reactive mode needs them"):
        Planner(lattice_task, PlannerConfig(mode="reactive"))
    with pytest.raises(ConfigError, match="tell the planner Candidates"):
        Planner(lattice_task).step(0.0, belief({0: 0.9}), done=[], current=None)
    with pytest.raises(UnknownActionError, match=r"unknown robot actions \['R9'\]"):
        Planner(lattice_task).step(0.0, Candidates(("a",), np.ones(1), (("R9",),)), done=[], current=None)
    for args, words in (
        ((("a", "b"), np.array([0.3, 0.7]), ((), ())), "best first"),
        ((("a",), np.array([0.5]), ((),)), "sum to 1"),
        ((("a", "b"), np.array([1.0]), ((),)), "2 names, 1 rests, 1 probabilities"),
        ((("a",), np.array([np.nan]), ((),)), "finite non-negative"),
    ):
        with pytest.raises(ConfigError, match=words):
            Candidates(*args)  # type: ignore[arg-type]


def test_works_on_plan_inference_estimates() -> None:
    pi, pl = PlanInference(DESKTOP), alg1()
    est = pi.run(["H1"] * 10)[-1]  # P1 and P2 tie: both need R1 next
    d = pl.step(1.0, Belief.from_estimate(est), done=[], current=None)
    assert d.execute == "R1" and "agree on R1" in d.reason
    est = pi.run(["H2"] * 10 + ["H3"] * 10 + ["H4"] * 10)[-1]  # the system fan second: P1
    d = pl.step(2.0, Belief.from_estimate(est), done=["R1"], current=None)
    assert d.buffer == ("R2", "R3") and "remaining actions of P1" in d.reason


# -- bad inputs ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("threshold", [0.0, -0.1, 1.01, math.nan])
def test_threshold_out_of_range_raises(threshold: float) -> None:
    with pytest.raises(ConfigError, match=r"threshold must lie in \(0, 1\]"):
        PlannerConfig(threshold=threshold)


def test_unknown_mode_policy_or_floor_raises() -> None:
    with pytest.raises(ConfigError, match="reactive, oracle, causal, proposed"):
        PlannerConfig(mode="psychic")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="hedge, algorithm1"):
        PlannerConfig(policy="greedy")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"plausible must lie in \(0, 0.5\]"):
        PlannerConfig(plausible=0.6)


def test_unknown_action_names_raise_listing_the_allowed_ones() -> None:
    pl, b = Planner(DESKTOP), belief({0: 0.9})
    with pytest.raises(UnknownActionError, match=r"'R9' in done; allowed robot actions: R1, R2, R3"):
        pl.step(0.0, b, done=["R9"], current=None)
    with pytest.raises(UnknownActionError, match=r"'H2' in current; allowed robot actions: R1, R2, R3"):
        pl.step(0.0, b, done=[], current="H2")
    with pytest.raises(UnknownActionError, match=r"'R1' in finished_human; allowed: H1, H2"):
        pl.step(0.0, b, done=[], current=None, finished_human=["R1"])
    with pytest.raises(ConfigError, match="also in done"):
        pl.step(0.0, b, done=["R1"], current="R1")


def test_bad_beliefs_raise() -> None:
    pl = Planner(DESKTOP)
    with pytest.raises(ConfigError, match="belief has 5 plans, task 'desktop_assembly' has 6"):
        pl.step(0.0, Belief(np.full(5, 0.2), np.zeros(5, dtype=np.int64), 0, 1), done=[], current=None)
    with pytest.raises(ConfigError, match="finite non-negative"):
        Belief(np.array([np.nan, 0.5, 0.5]), np.zeros(3, dtype=np.int64), 1, 2)
    with pytest.raises(ConfigError, match="must sum to 1"):
        Belief(np.array([0.5, 0.4]), np.zeros(2, dtype=np.int64), 0, 1)
    with pytest.raises(ConfigError, match="2 integers"):
        Belief(np.array([0.5, 0.5]), np.array([0.5, 1.0]), 0, 1)
    with pytest.raises(ConfigError, match="below the maximum"):
        Belief(np.array([0.3, 0.7]), np.zeros(2, dtype=np.int64), 0, 1)
    with pytest.raises(ConfigError, match="differ from the best"):
        Belief(np.array([0.7, 0.3]), np.zeros(2, dtype=np.int64), 0, 0)
    with pytest.raises(ConfigError, match="position 9 of plan P1 is outside its steps 0..8"):
        pl.step(0.0, belief({0: 0.9}, {0: 9}), done=[], current=None)
    with pytest.raises(ConfigError, match="needs a Belief"):
        pl.step(0.0, None, done=[], current=None)
    with pytest.raises(ConfigError, match=r"0\.\.5"):
        Belief.certain(N, 6, 0)


def test_reactive_brings_a_first_step_tool_only_when_the_next_subtask_is_forced() -> None:
    from workmate.task import Action, RobotAction, Step, Subtask, Task

    def task(precedence: tuple[tuple[str, str], ...]) -> Task:
        return Task(
            name="two_parts",
            motions=("fetching", "receiving"),
            objects=("part", "tool"),
            actions={"F": Action("F", "fetching", "part"), "G": Action("G", "receiving", "tool")},
            subtasks=(Subtask("a", (Step("F"),)), Subtask("b", (Step("G", needs="T"),))),
            robot_actions={"T": RobotAction("T", "delivering", "tool")},
            precedence=precedence,
        )

    free = Planner(task(()), PlannerConfig(mode="reactive"))
    assert free.step(0.0, None, done=[], current=None, finished_human=[]).execute is None  # a or b first: wait
    assert free.step(1.0, None, done=[], current=None, finished_human=["F"]).execute == "T"  # only b is left
    chain = Planner(task((("a", "b"),)), PlannerConfig(mode="reactive"))
    assert chain.step(0.0, None, done=[], current=None, finished_human=[]).execute is None  # a, no tool
    d = chain.step(1.0, None, done=[], current=None, finished_human=["F"])
    assert d.execute == "T" and d.commit


def test_candidates_from_the_lattice_do_not_guess_the_order_of_the_subtasks_to_come() -> None:
    """At the end of the first subtask, its tool delivered, the lattice's best candidate needs nothing more in
    its subtask: it is split by what comes first after it (R2 or R3, one completion each), so the robot holds a
    tool instead of carrying one to the person; told R1 only, each split hypothesis lists the others after."""
    from workmate.recognition.lattice import LatticeInference

    lattice_task = dataclasses.replace(DESKTOP, inference="lattice")
    li = LatticeInference.for_task(lattice_task)
    est = None
    for a in ("H1", "H2", "H3"):
        for _ in range(10):
            est = li.step(a)
    assert est is not None
    b = Candidates.from_lattice(est, done=["R1"])
    top = {n: float(p) for n, p in zip(b.names, b.posterior, strict=True) if p > 0.05}
    assert set(top) == {"next R2, R3", "next R3, R2"} and abs(top["next R2, R3"] - 0.5) < 0.05
    assert set(b.rests[:2]) == {("R2", "R3"), ("R3", "R2")}
    d = Planner(lattice_task).step(0.0, b, done=["R1"], current=None)
    assert d.execute in ("R2", "R3") and not d.commit  # fetched and held, not carried
    li.reset()
    for a in ("H1", "H2"):
        for _ in range(10):
            est = li.step(a)
    waiting = Candidates.from_lattice(est)  # waiting for R1: the subtask's own step needs it, then R2 and R3
    assert waiting.names[0] == "next R1, R2, R3" and waiting.posterior[0] > 0.9

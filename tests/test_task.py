"""Tasks, task files and the generated plan library (paper Section II, Fig. 1)."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import math
import random
import re
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from taskdocs import MINI_TASK_DOC
from workmate.errors import ConfigError, ReferencePositionError, TaskFileError, UnknownActionError, WorkmateError
from workmate.task import (
    BUILTIN_TASKS,
    Action,
    Plan,
    RobotAction,
    Step,
    Subtask,
    Task,
    count_plans,
    load_task,
    task_from_dict,
)
from workmate.task.plans import (
    ADMISSION_REFERENCE_RATE_HZ,
    PlanCount,
    lattice_size,
    library_cost,
    plan_count,
    plan_of,
    random_plan,
    trie_size,
)

CPU, SYS, TAPE = "install_cpu_fan", "install_system_fan", "tape_cables"

# The paper's (motion, object) pairs of the desktop assembly (Section II, footnote 1).
DESKTOP_ACTIONS = {
    "H1": ("fetching", "cpu_fan"),
    "H2": ("receiving", "screwdriver_a"),
    "H3": ("screwing", "cpu_fan"),
    "H4": ("fetching", "system_fan"),
    "H5": ("receiving", "screwdriver_b"),
    "H6": ("screwing", "system_fan"),
    "H7": ("taping", "cables"),
    "H8": ("receiving", "scissors"),
    "H9": ("cutting", "tape"),
}
DESKTOP_ROBOT = {
    "R1": ("delivering", "screwdriver_a"),
    "R2": ("delivering", "screwdriver_b"),
    "R3": ("delivering", "scissors"),
}
# Plan 1 ... Plan 6 of the paper: subtask order, human action sequence, robot action sequence.
DESKTOP_PLANS = [
    ((CPU, SYS, TAPE), "H1 H2 H3 H4 H5 H6 H7 H8 H9", "R1 R2 R3"),
    ((CPU, TAPE, SYS), "H1 H2 H3 H7 H8 H9 H4 H5 H6", "R1 R3 R2"),
    ((SYS, CPU, TAPE), "H4 H5 H6 H1 H2 H3 H7 H8 H9", "R2 R1 R3"),
    ((SYS, TAPE, CPU), "H4 H5 H6 H7 H8 H9 H1 H2 H3", "R2 R3 R1"),
    ((TAPE, CPU, SYS), "H7 H8 H9 H1 H2 H3 H4 H5 H6", "R3 R1 R2"),
    ((TAPE, SYS, CPU), "H7 H8 H9 H4 H5 H6 H1 H2 H3", "R3 R2 R1"),
]

CARD_ACTIONS = [  # the recording's 12 labels, ids 0..11
    "take_card",
    "take_red_sharpie",
    "draw_lines",
    "take_baymax",
    "take_scissors",
    "cut_out_baymax",
    "take_glue_stick",
    "put_glue_on_baymax",
    "stick_baymax_on_card",
    "take_black_sharpie",
    "write_words",
    "bring_item_back",
]


@pytest.fixture(scope="module")
def desktop() -> Task:
    return load_task("desktop_assembly")


@pytest.fixture(scope="module")
def card() -> Task:
    return load_task("card_task")


# -- helpers ------------------------------------------------------------------------------------------------


def unordered_task(
    n: int,
    precedence: Sequence[tuple[str, str]] = (),
    max_plans: int = 100_000,
    max_reference_cells: int = 2_000_000,
    inference: str = "auto",
) -> Task:
    """``n`` one-step subtasks s0..s{n-1} (each its own action a_i = (m, o_i)), built in Python."""
    return Task(
        name=f"unordered_{n}",
        motions=("m",),
        objects=tuple(f"o{i}" for i in range(n)),
        actions={f"a{i}": Action(f"a{i}", "m", f"o{i}") for i in range(n)},
        subtasks=tuple(Subtask(f"s{i}", (Step(f"a{i}"),)) for i in range(n)),
        precedence=tuple(precedence),
        max_plans=max_plans,
        max_reference_cells=max_reference_cells,
        inference=inference,
    )


def unordered_doc(n: int, precedence: Sequence[Sequence[str]] = (), max_plans: int | None = None) -> dict[str, Any]:
    """The task-file document of :func:`unordered_task`."""
    doc: dict[str, Any] = {
        "name": f"unordered_{n}",
        "motions": ["m"],
        "objects": [f"o{i}" for i in range(n)],
        "actions": {f"a{i}": {"motion": "m", "object": f"o{i}"} for i in range(n)},
        "subtasks": {f"s{i}": {"steps": [f"a{i}"]} for i in range(n)},
        "precedence": [list(p) for p in precedence],
    }
    if max_plans is not None:
        doc["max_plans"] = max_plans
    return doc


def brute_force_orders(n: int, precedence: Sequence[tuple[int, int]]) -> list[tuple[int, ...]]:
    """Every permutation of range(n) with a before b for each (a, b), in lexicographic order."""
    out = []
    for perm in itertools.permutations(range(n)):
        pos = {s: i for i, s in enumerate(perm)}
        if all(pos[a] < pos[b] for a, b in precedence):
            out.append(perm)
    return out


def random_dag(rng: random.Random, n: int) -> list[tuple[int, int]]:
    """Random precedence pairs, acyclic because each edge goes up a random ranking."""
    rank = rng.sample(range(n), n)
    density = rng.choice([0.1, 0.2, 0.35, 0.5])
    return [(i, j) for i in range(n) for j in range(n) if rank[i] < rank[j] and rng.random() < density]


def common_prefix(a: Sequence[str], b: Sequence[str]) -> int:
    k = 0
    while k < min(len(a), len(b)) and a[k] == b[k]:
        k += 1
    return k


VALID_DOC: dict[str, Any] = MINI_TASK_DOC


def write_doc(tmp_path: Path, doc: object, name: str = "task.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def write_text(tmp_path: Path, text: str, name: str = "task.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def load_error(path: Path) -> TaskFileError:
    with pytest.raises(TaskFileError) as info:
        load_task(path)
    exc = info.value
    assert exc.source == str(path)
    assert str(exc).startswith(f"{path}: {exc.field}: ")
    return exc


def doc_error(tmp_path: Path, edit: Any) -> TaskFileError:
    """Write VALID_DOC changed by ``edit(doc)`` and return the error loading it raises."""
    doc = copy.deepcopy(VALID_DOC)
    edit(doc)
    return load_error(write_doc(tmp_path, doc))


# -- the built-in desktop assembly ----------------------------------------------------------------------------


def test_builtin_names() -> None:
    assert BUILTIN_TASKS == ("desktop_assembly", "card_task")


def test_desktop_subtasks(desktop: Task) -> None:
    assert desktop.name == "desktop_assembly"
    assert desktop.source == "<builtin:desktop_assembly>"
    assert [s.name for s in desktop.subtasks] == [CPU, SYS, TAPE]
    assert desktop.precedence == ()
    steps = {s.name: [(st.action, st.needs) for st in s.steps] for s in desktop.subtasks}
    assert steps == {
        CPU: [("H1", None), ("H2", "R1"), ("H3", None)],
        SYS: [("H4", None), ("H5", "R2"), ("H6", None)],
        TAPE: [("H7", None), ("H8", "R3"), ("H9", None)],
    }


def test_desktop_actions(desktop: Task) -> None:
    assert {k: (a.motion, a.object) for k, a in desktop.actions.items()} == DESKTOP_ACTIONS
    assert list(desktop.actions) == [f"H{i}" for i in range(1, 10)]
    assert all(k == a.name for k, a in desktop.actions.items())
    assert {k: (r.motion, r.object) for k, r in desktop.robot_actions.items()} == DESKTOP_ROBOT
    assert desktop.motions == ("fetching", "receiving", "screwing", "taping", "cutting")


def test_desktop_has_the_papers_six_plans_in_order(desktop: Task) -> None:
    plans = desktop.plans
    assert len(plans) == 6 == count_plans(desktop) == len(desktop.library)
    for g, (plan, (subs, human, robot)) in enumerate(zip(plans, DESKTOP_PLANS, strict=True)):
        assert plan.index == g
        assert plan.name == f"P{g + 1}"
        assert plan.subtasks == subs
        assert plan.human_actions == tuple(human.split())
        assert plan.robot_actions == tuple(robot.split())
        assert plan.to_dict() == {
            "name": f"P{g + 1}",
            "subtasks": list(subs),
            "human_actions": human.split(),
            "robot_actions": robot.split(),
        }


def test_desktop_reference_arrays(desktop: Task) -> None:
    lib = desktop.library
    assert lib.ref_motion.shape == lib.ref_object.shape == (6, 9)
    assert lib.lengths.tolist() == [9] * 6
    for g, plan in enumerate(lib.plans):
        for j, name in enumerate(plan.human_actions):
            assert (lib.ref_motion[g, j], lib.ref_object[g, j]) == desktop.encode(name)
    with pytest.raises(ValueError):
        lib.ref_motion[0, 0] = 1  # read-only


def test_library_is_generated_once(desktop: Task) -> None:
    assert desktop.library is desktop.library
    assert desktop.plans is desktop.plans


# -- the card task ------------------------------------------------------------------------------------------


def test_card_task(card: Task) -> None:
    assert card.name == "card_task"
    assert list(card.actions) == CARD_ACTIONS
    assert len(card.actions) == 12
    assert [s.name for s in card.subtasks] == ["form_the_base", "stick_baymax_on", "write_happy_birthday"]
    assert dict(card.robot_actions) == {}
    assert len(card.plans) == 6 == count_plans(card)
    assert len({p.subtasks for p in card.plans}) == 6
    for plan in card.plans:
        assert plan.robot_actions == ()
        assert len(plan.human_actions) == 17
        assert set(plan.human_actions) == set(CARD_ACTIONS)
        assert plan.next_robot_action(0) is None
    assert card.plans[0].human_actions[:5] == (
        "take_card",
        "bring_item_back",
        "take_red_sharpie",
        "bring_item_back",
        "draw_lines",
    )


# -- plan counts and enumeration --------------------------------------------------------------------------


@pytest.mark.parametrize("n", range(1, 7))
def test_unordered_subtasks_give_n_factorial_plans_python(n: int) -> None:
    task = unordered_task(n)
    assert count_plans(task) == math.factorial(n) == len(task.plans)
    assert [p.subtasks for p in task.plans] == [
        tuple(f"s{i}" for i in perm) for perm in itertools.permutations(range(n))
    ]


@pytest.mark.parametrize("n", range(1, 7))
def test_unordered_subtasks_give_n_factorial_plans_from_dict(n: int) -> None:
    task = task_from_dict(unordered_doc(n))
    assert task.source == "<dict>"
    assert count_plans(task) == math.factorial(n) == len(task.plans)
    assert len({p.human_actions for p in task.plans}) == math.factorial(n)


def test_seven_unordered_subtasks_give_5040_plans() -> None:
    task = unordered_task(7)
    assert count_plans(task) == 5040
    assert len(task.plans) == 5040
    assert len({p.subtasks for p in task.plans}) == 5040
    assert [p.index for p in task.plans] == list(range(5040))
    assert task.plans[-1].subtasks == tuple(f"s{i}" for i in reversed(range(7)))


def test_count_needs_no_enumeration() -> None:
    # would be far too slow to enumerate, and far past the default reference budget
    task = unordered_task(12, max_plans=10**9, max_reference_cells=10**10)
    assert count_plans(task) == math.factorial(12)


@pytest.mark.parametrize("reverse", [False, True])
def test_chain_gives_one_plan(reverse: bool) -> None:
    order = list(range(6))[:: -1 if reverse else 1]
    chain = [(f"s{a}", f"s{b}") for a, b in itertools.pairwise(order)]
    task = unordered_task(6, chain)
    assert count_plans(task) == 1
    assert [p.subtasks for p in task.plans] == [tuple(f"s{i}" for i in order)]


@pytest.mark.parametrize(
    ("n", "precedence", "expected"),
    [
        (3, [(0, 1)], 3),  # 3! / 2
        (4, [(0, 1), (2, 3)], 6),  # two independent pairs: 4! / (2 * 2)
        (4, [(0, 1), (0, 2), (1, 3), (2, 3)], 2),  # diamond
        (4, [(0, 1), (0, 2), (0, 3)], 6),  # one first, the rest free
        (5, [(0, 1), (1, 2)], 20),  # chain of 3 interleaved with 2 free: 5! / 3!
        (5, [(0, 1), (1, 2), (0, 2)], 20),  # a redundant (transitive) constraint changes nothing
    ],
)
def test_small_partial_orders(n: int, precedence: list[tuple[int, int]], expected: int) -> None:
    task = unordered_task(n, [(f"s{a}", f"s{b}") for a, b in precedence])
    assert count_plans(task) == expected == len(task.plans)
    assert [p.subtasks for p in task.plans] == [
        tuple(f"s{i}" for i in perm) for perm in brute_force_orders(n, precedence)
    ]


@pytest.mark.parametrize("seed", range(30))
def test_random_partial_orders_match_brute_force(seed: int) -> None:
    rng = random.Random(seed)
    n = rng.choice([5, 6])
    dag = random_dag(rng, n)
    expected = brute_force_orders(n, dag)
    task = unordered_task(n, [(f"s{a}", f"s{b}") for a, b in dag])
    assert count_plans(task) == len(expected)
    assert [p.subtasks for p in task.plans] == [tuple(f"s{i}" for i in perm) for perm in expected]
    assert [p.index for p in task.plans] == list(range(len(expected)))


@st.composite
def random_tasks(draw: st.DrawFn) -> tuple[Task, list[tuple[int, int]]]:
    """Small tasks whose subtasks share actions (so plans share prefixes across subtask borders)."""
    n = draw(st.integers(1, 5))
    k = draw(st.integers(1, 4))
    steps = [draw(st.lists(st.integers(0, k - 1), min_size=1, max_size=3)) for _ in range(n)]
    used = sorted({a for s in steps for a in s})
    rank = draw(st.permutations(range(n)))
    candidates = [(i, j) for i in range(n) for j in range(n) if rank[i] < rank[j]]
    dag = draw(st.lists(st.sampled_from(candidates), unique=True)) if candidates else []
    task = Task(
        name="random",
        motions=("m",),
        objects=tuple(f"o{a}" for a in used),
        actions={f"a{a}": Action(f"a{a}", "m", f"o{a}") for a in used},
        subtasks=tuple(Subtask(f"s{i}", tuple(Step(f"a{a}") for a in s)) for i, s in enumerate(steps)),
        precedence=tuple((f"s{a}", f"s{b}") for a, b in dag),
    )
    return task, dag


@settings(max_examples=60, deadline=None)
@given(random_tasks())
def test_plan_library_properties(case: tuple[Task, list[tuple[int, int]]]) -> None:
    task, dag = case
    n = len(task.subtasks)
    expected = brute_force_orders(n, dag)
    plans = task.plans
    assert count_plans(task) == len(plans) == len(expected)
    by_name = task.subtask_by_name
    for plan, perm in zip(plans, expected, strict=True):
        assert plan.subtasks == tuple(f"s{i}" for i in perm)
        assert plan.steps == tuple(st for name in plan.subtasks for st in by_name[name].steps)
    lib = task.library
    for g, pg in enumerate(plans):
        prefix = lib.shared_prefix(g)
        assert prefix.tolist() == [common_prefix(pg.human_actions, ph.human_actions) for ph in plans]
        for k in range(len(pg.human_actions) + 1):
            got = lib.consistent_plans(pg.human_actions[:k])
            assert g in got
            assert got == [h for h in range(len(plans)) if prefix[h] >= k]


# -- Plan and PlanLibrary helpers ---------------------------------------------------------------------------


def test_robot_actions_from(desktop: Task) -> None:
    p1, p2 = desktop.plans[0], desktop.plans[1]
    assert p1.robot_actions_from(0) == ("R1", "R2", "R3")
    assert p1.robot_actions_from(1) == ("R1", "R2", "R3")  # the step at j (H2, needs R1) is included
    assert p1.robot_actions_from(2) == ("R2", "R3")
    assert p1.robot_actions_from(5) == ("R3",)
    assert p1.robot_actions_from(8) == ()
    assert p2.robot_actions_from(2) == ("R3", "R2")
    assert p1.robot_actions_from(0, done=["R1"]) == ("R2", "R3")
    assert p1.robot_actions_from(0, done=iter(["R2"])) == ("R1", "R3")
    assert p1.robot_actions_from(0, done={"R1", "R2", "R3"}) == ()


@pytest.mark.parametrize("j", [-1, 9, 100])
def test_robot_actions_from_outside_the_plan(desktop: Task, j: int) -> None:
    with pytest.raises(ReferencePositionError, match=rf"position {j} is outside plan P1; allowed: 0\.\.8"):
        desktop.plans[0].robot_actions_from(j)
    with pytest.raises(IndexError, match="P1"):  # still an IndexError for callers that catch the builtin
        desktop.plans[0].next_human_action(j)


def test_next_robot_action(desktop: Task) -> None:
    p1, p6 = desktop.plans[0], desktop.plans[5]
    assert p1.next_robot_action(0) == "R1"
    assert p1.next_robot_action(2) == "R2"
    assert p1.next_robot_action(6) == "R3"
    assert p1.next_robot_action(8) is None
    assert p1.next_robot_action(0, done=("R1",)) == "R2"
    assert p1.next_robot_action(0, done=("R1", "R2")) == "R3"
    assert p1.next_robot_action(0, done=("R1", "R2", "R3")) is None
    assert p6.next_robot_action(0) == "R3"
    assert p6.next_robot_action(0, done=["R3"]) == "R2"


def test_next_human_action_in_desktop(desktop: Task) -> None:
    p2 = desktop.plans[1]
    seq = p2.human_actions
    for j in range(len(seq) - 1):
        assert p2.next_human_action(j) == seq[j + 1]
    assert p2.next_human_action(len(seq) - 1) is None


def test_next_human_action_skips_repeats() -> None:
    task = Task(
        name="repeats",
        motions=("m",),
        objects=("x", "y", "z"),
        actions={n: Action(n, "m", o) for n, o in (("a", "x"), ("b", "y"), ("c", "z"))},
        subtasks=(
            Subtask("first", (Step("a"), Step("a"))),
            Subtask("second", (Step("a"), Step("b"), Step("b"))),
            Subtask("third", (Step("c"),)),
        ),
        precedence=(("first", "second"), ("second", "third")),
    )
    (plan,) = task.plans
    assert plan.human_actions == ("a", "a", "a", "b", "b", "c")
    assert plan.next_human_action(0) == "b"  # skips the repeated a's, across the subtask border
    assert plan.next_human_action(2) == "b"
    assert plan.next_human_action(3) == "c"
    assert plan.next_human_action(4) == "c"
    assert plan.next_human_action(5) is None
    last_is_repeated = Task(
        name="tail",
        motions=("m",),
        objects=("x", "y"),
        actions={"a": Action("a", "m", "x"), "b": Action("b", "m", "y")},
        subtasks=(Subtask("only", (Step("b"), Step("a"), Step("a"))),),
    )
    assert last_is_repeated.plans[0].next_human_action(1) is None


def test_consistent_plans(desktop: Task, card: Task) -> None:
    lib = desktop.library
    assert lib.consistent_plans(()) == [0, 1, 2, 3, 4, 5]
    assert lib.consistent_plans(("H1",)) == [0, 1]
    assert lib.consistent_plans(("H1", "H2", "H3")) == [0, 1]
    assert lib.consistent_plans(("H1", "H2", "H3", "H7")) == [1]
    assert lib.consistent_plans(("H4",)) == [2, 3]
    assert lib.consistent_plans(("H7", "H8", "H9", "H4")) == [5]
    assert lib.consistent_plans(tuple("H7 H8 H9 H4 H5 H6 H1 H2 H3".split())) == [5]
    assert lib.consistent_plans(("H2",)) == []  # no plan starts by receiving a screwdriver
    assert lib.consistent_plans(("H1", "H3")) == []
    assert lib.consistent_plans(tuple(f"H{i}" for i in range(1, 10)) + ("H1",)) == []  # longer than any plan
    assert card.library.consistent_plans(("take_card", "bring_item_back")) == [0, 1]
    assert card.library.consistent_plans(("take_black_sharpie",)) == [4, 5]


def test_shared_prefix(desktop: Task, card: Task) -> None:
    lib = desktop.library
    assert lib.shared_prefix(0).tolist() == [9, 3, 0, 0, 0, 0]
    assert lib.shared_prefix(1).tolist() == [3, 9, 0, 0, 0, 0]
    assert lib.shared_prefix(3).tolist() == [0, 0, 3, 9, 0, 0]
    assert lib.shared_prefix(5).tolist() == [0, 0, 0, 0, 3, 9]
    assert lib.shared_prefix(0).dtype == np.int64
    assert card.library.shared_prefix(0).tolist() == [17, 5, 0, 0, 0, 0]
    assert card.library.shared_prefix(2).tolist() == [0, 0, 17, 9, 0, 0]


# -- Task.encode --------------------------------------------------------------------------------------------


def test_encode_action_name_and_pair(desktop: Task) -> None:
    for name, (motion, obj) in DESKTOP_ACTIONS.items():
        expected = (desktop.motions.index(motion), desktop.objects.index(obj))
        assert desktop.encode(name) == expected
        assert desktop.encode(desktop.actions[name]) == expected
        assert desktop.encode((motion, obj)) == expected
        assert desktop.encode([motion, obj]) == expected  # type: ignore[arg-type]
    assert desktop.encode("H1") == (0, 0)
    assert desktop.encode("H9") == (4, 6)
    assert desktop.encode(Action("foreign", "screwing", "tape")) == (2, 6)


def test_encode_pair_no_action_combines(desktop: Task) -> None:
    assert desktop.action_for("screwing", "tape") is None
    assert desktop.encode(("screwing", "tape")) == (2, 6)
    assert desktop.encode(("cutting", "cpu_fan")) == (4, 0)
    assert desktop.action_for("screwing", "cpu_fan") == desktop.actions["H3"]


@pytest.mark.parametrize(
    ("observed", "bad", "allowed"),
    [
        ("H10", "H10", "allowed actions: H1, H2, H3, H4, H5, H6, H7, H8, H9"),
        ("R1", "R1", "allowed actions: H1, H2"),  # a robot action is not an observed human action
        (("flying", "tape"), "flying", "allowed motions: cutting, fetching, receiving, screwing, taping"),
        (("screwing", "hammer"), "hammer", "allowed objects: cables, cpu_fan, scissors"),
        (Action("x", "flying", "tape"), "flying", "allowed motions:"),
    ],
)
def test_encode_unknown_raises(desktop: Task, observed: Any, bad: str, allowed: str) -> None:
    with pytest.raises(UnknownActionError) as info:
        desktop.encode(observed)
    msg = str(info.value)
    assert allowed in msg
    assert repr(bad) in msg
    assert "desktop_assembly" in msg


@pytest.mark.parametrize("observed", [42, ("screwing",), ("a", "b", "c"), None])
def test_encode_not_a_pair(desktop: Task, observed: Any) -> None:
    with pytest.raises(UnknownActionError, match="pair"):
        desktop.encode(observed)


def test_unknown_action_error_hierarchy() -> None:
    assert issubclass(UnknownActionError, ValueError)
    assert issubclass(UnknownActionError, WorkmateError)


# -- loading valid files ------------------------------------------------------------------------------------


def test_load_valid_file(tmp_path: Path) -> None:
    path = write_doc(tmp_path, VALID_DOC)
    for arg in (path, str(path)):
        task = load_task(arg)
        assert task.source == str(path)
        assert task.name == "mini"
        assert task.description == "a small valid task"
        assert [p.subtasks for p in task.plans] == [("mount_part", "place_lid"), ("place_lid", "mount_part")]
        assert task.plans[0].human_actions == ("fetch_part", "screw_part", "fetch_lid")
        assert task.plans[1].robot_actions == ("deliver_tool",)
        assert task.subtask_by_name["mount_part"].steps == (Step("fetch_part"), Step("screw_part", "deliver_tool"))


def test_load_file_with_precedence_and_max_plans(tmp_path: Path) -> None:
    doc = unordered_doc(4, precedence=[["s3", "s0"]], max_plans=12)
    task = load_task(write_doc(tmp_path, doc))
    assert task.max_plans == 12
    assert task.precedence == (("s3", "s0"),)
    assert len(task.plans) == 12
    assert all(p.subtasks.index("s3") < p.subtasks.index("s0") for p in task.plans)


def test_robot_motion_defaults_to_delivering(tmp_path: Path) -> None:
    doc = copy.deepcopy(VALID_DOC)
    doc["robot_actions"] = {"deliver_tool": {"object": "tool"}}
    task = load_task(write_doc(tmp_path, doc))
    assert task.robot_actions["deliver_tool"] == RobotAction("deliver_tool", "delivering", "tool")


def test_builtin_task_files_round_trip(tmp_path: Path) -> None:
    """A copy of a built-in task file loads to the same plans as the built-in."""
    for name in BUILTIN_TASKS:
        builtin = load_task(name)
        text = (Path(__file__).parents[1] / "src/workmate/task/builtin" / f"{name}.yaml").read_text("utf-8")
        copy_ = load_task(write_text(tmp_path, text, f"{name}.yaml"))
        assert copy_.source == str(tmp_path / f"{name}.yaml")
        assert [p.to_dict() for p in copy_.plans] == [p.to_dict() for p in builtin.plans]


# -- TaskFileError: every case ------------------------------------------------------------------------------


def test_task_file_error_hierarchy(tmp_path: Path) -> None:
    assert issubclass(TaskFileError, ValueError)
    assert issubclass(TaskFileError, WorkmateError)
    with pytest.raises(ValueError):
        load_task(tmp_path / "missing.yaml")
    with pytest.raises(WorkmateError):
        load_task(tmp_path / "missing.yaml")
    exc = TaskFileError("f.yaml", "motions", "bad")
    assert (exc.source, exc.field, exc.detail, str(exc)) == ("f.yaml", "motions", "bad", "f.yaml: motions: bad")


def test_unknown_motion(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d["actions"]["screw_part"].update(motion="hammering"))
    assert exc.field == "actions.screw_part.motion"
    assert "'hammering'" in str(exc)
    assert "allowed motions: fetching, screwing" in str(exc)


def test_unknown_object(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d["actions"]["fetch_lid"].update(object="cover"))
    assert exc.field == "actions.fetch_lid.object"
    assert "'cover'" in str(exc)
    assert "allowed objects: lid, part, tool" in str(exc)


def test_unknown_robot_motion_and_object(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d["robot_actions"]["deliver_tool"].update(motion="throwing"))
    assert exc.field == "robot_actions.deliver_tool.motion"
    assert "'throwing'" in str(exc) and "allowed: delivering" in str(exc)
    exc = doc_error(tmp_path, lambda d: d["robot_actions"]["deliver_tool"].update(object="wrench"))
    assert exc.field == "robot_actions.deliver_tool.object"
    assert "'wrench'" in str(exc) and "allowed objects: lid, part, tool" in str(exc)


DUPLICATE_ACTION_KEY = """\
name: dup
motions: [fetching]
objects: [part, lid]
actions:
  fetch_part: {motion: fetching, object: part}
  fetch_part: {motion: fetching, object: lid}
subtasks:
  s: {steps: [fetch_part]}
"""

DUPLICATE_SUBTASK_KEY = """\
name: dup
motions: [fetching]
objects: [part]
actions:
  fetch_part: {motion: fetching, object: part}
subtasks:
  s: {steps: [fetch_part]}
  s: {steps: [fetch_part]}
"""


@pytest.mark.parametrize(
    ("text", "key", "line"), [(DUPLICATE_ACTION_KEY, "fetch_part", 6), (DUPLICATE_SUBTASK_KEY, "s", 8)]
)
def test_duplicate_yaml_key(tmp_path: Path, text: str, key: str, line: int) -> None:
    """Plain YAML would silently keep the last value; the loader rejects the file and points at the key."""
    exc = load_error(write_text(tmp_path, text))
    assert exc.field == "(yaml)"
    assert f"duplicate key {key!r}" in str(exc)
    assert "each name may appear once" in str(exc)
    assert f"line {line}" in str(exc)


@pytest.mark.parametrize("fld", ["motions", "objects"])
def test_duplicate_names_in_a_list(tmp_path: Path, fld: str) -> None:
    exc = doc_error(tmp_path, lambda d: d[fld].append(d[fld][0]))
    assert exc.field == fld
    assert f"duplicate names [{VALID_DOC[fld][0]!r}]" in str(exc)
    assert "each name may appear once" in str(exc)


def test_duplicate_subtask_names_in_python() -> None:
    with pytest.raises(TaskFileError) as info:
        Task(
            name="dup",
            motions=("m",),
            objects=("o",),
            actions={"a": Action("a", "m", "o")},
            subtasks=(Subtask("s", (Step("a"),)), Subtask("s", (Step("a"),))),
        )
    exc = info.value
    assert (exc.source, exc.field) == ("<python>", "subtasks")
    assert "duplicate subtask names ['s']" in str(exc) and "each name may appear once" in str(exc)


def test_duplicate_motion_object_pair(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d["actions"]["fetch_lid"].update(object="part"))
    assert exc.field == "actions"
    assert "'fetch_part', 'fetch_lid'" in str(exc) and "fetching/part" in str(exc)


def test_human_and_robot_action_share_a_name(tmp_path: Path) -> None:
    def edit(d: dict[str, Any]) -> None:
        d["robot_actions"]["fetch_lid"] = {"object": "tool"}

    exc = doc_error(tmp_path, edit)
    assert exc.field == "robot_actions"
    assert "['fetch_lid']" in str(exc) and "both a human and a robot action" in str(exc)


def test_action_used_in_no_subtask(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d["actions"].update(screw_lid={"motion": "screwing", "object": "lid"}))
    assert exc.field == "actions"
    assert "['screw_lid']" in str(exc)
    assert "used in no subtask; use or remove them" in str(exc)


def test_step_names_unknown_action(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d["subtasks"]["place_lid"]["steps"].append("screw_lid"))
    assert exc.field == "subtasks.place_lid.steps[1]"
    assert "unknown action 'screw_lid'" in str(exc)
    assert "allowed actions: fetch_lid, fetch_part, screw_part" in str(exc)


def test_needs_names_unknown_robot_action(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d["subtasks"]["mount_part"]["steps"][1].update(needs="deliver_glue"))
    assert exc.field == "subtasks.mount_part.steps[1].needs"
    assert "unknown robot action 'deliver_glue'" in str(exc)
    assert "allowed: deliver_tool" in str(exc)


def test_needs_without_robot_actions(tmp_path: Path) -> None:
    def edit(d: dict[str, Any]) -> None:
        del d["robot_actions"]

    exc = doc_error(tmp_path, edit)
    assert exc.field == "subtasks.mount_part.steps[1].needs"
    assert "allowed: (none declared)" in str(exc)


def test_subtask_without_steps(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d["subtasks"].update(empty={"steps": []}))
    assert exc.field == "subtasks.empty.steps"
    assert "at least one step" in str(exc)


def test_precedence_cycle(tmp_path: Path) -> None:
    doc = unordered_doc(4, precedence=[["s0", "s1"], ["s1", "s2"], ["s2", "s0"]])
    exc = load_error(write_doc(tmp_path, doc))
    assert exc.field == "precedence"
    assert "cycle" in str(exc)
    rotations = ["s0 -> s1 -> s2 -> s0", "s1 -> s2 -> s0 -> s1", "s2 -> s0 -> s1 -> s2"]
    assert any(r in str(exc) for r in rotations), str(exc)
    assert "s3" not in str(exc).split("cycle", 1)[1]


def test_precedence_two_cycle_among_others() -> None:
    with pytest.raises(TaskFileError) as info:
        unordered_task(5, [("s0", "s1"), ("s3", "s4"), ("s4", "s3")])
    assert info.value.field == "precedence"
    assert "s3 -> s4 -> s3" in str(info.value) or "s4 -> s3 -> s4" in str(info.value)


def test_precedence_bad_entries(tmp_path: Path) -> None:
    exc = load_error(write_doc(tmp_path, unordered_doc(3, precedence=[["s0", "s1"], ["s1", "s9"]])))
    assert exc.field == "precedence[1]"
    assert "unknown subtask 's9'" in str(exc) and "allowed subtasks: s0, s1, s2" in str(exc)
    exc = load_error(write_doc(tmp_path, unordered_doc(3, precedence=[["s2", "s2"]])))
    assert exc.field == "precedence[0]"
    assert "'s2' cannot precede itself" in str(exc)
    exc = load_error(write_doc(tmp_path, unordered_doc(3, precedence=[["s0", "s1", "s2"]])))
    assert exc.field == "precedence[0]"
    assert "expected a pair [before, after]" in str(exc)


def test_empty_task(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d.update(subtasks={}))
    assert exc.field == "subtasks"
    assert "no subtasks" in str(exc) and "declare at least one" in str(exc)


@pytest.mark.parametrize("fld", ["motions", "objects", "actions"])
def test_empty_declarations(tmp_path: Path, fld: str) -> None:
    exc = doc_error(tmp_path, lambda d: d.update({fld: [] if fld != "actions" else {}}))
    assert exc.field == fld
    assert "declare at least one" in str(exc)


def test_too_many_plans_with_listed_plans_only(tmp_path: Path) -> None:
    exc = load_error(write_doc(tmp_path, unordered_doc(7, max_plans=5000) | {"inference": "plans"}))
    assert exc.field == "subtasks"
    assert "5,040 plans" in str(exc)
    assert "limit of 5,000" in str(exc)
    assert "max_plans" in str(exc) and "precedence" in str(exc)
    assert not load_task(write_doc(tmp_path, unordered_doc(7, max_plans=5040) | {"inference": "plans"})).uses_lattice


def test_too_many_plans_by_default_is_rejected_before_enumeration() -> None:
    with pytest.raises(TaskFileError) as info:
        unordered_task(10, max_plans=100_000, inference="plans")
    assert "3,628,800 plans" in str(info.value) and "limit of 100,000" in str(info.value)


def test_a_task_past_the_enumeration_budget_goes_to_the_lattice(tmp_path: Path) -> None:
    """Past max_plans or the trie's cells the task loads, recognized over the lattice, and its plans are never
    listed: asking for them names the lattice and what to use instead."""
    start = time.perf_counter()
    task = load_task(write_doc(tmp_path, unordered_doc(12)))  # 479,001,600 plans
    assert task.uses_lattice and time.perf_counter() - start < 1.0
    with pytest.raises(TaskFileError, match="lattice of done-subtask sets.*random_plan"):
        _ = task.plans
    assert not unordered_task(8).uses_lattice  # within both budgets: listed
    # past the trie's budget only (40,320 plans, within max_plans)
    assert unordered_task(8, max_reference_cells=100_000).uses_lattice
    # asked for, within the budgets
    desktop = load_task("desktop_assembly")
    assert not desktop.uses_lattice
    assert dataclasses.replace(desktop, inference="lattice").uses_lattice


def test_a_lattice_past_its_budgets_is_refused_naming_the_figures() -> None:
    with pytest.raises(TaskFileError) as info:
        unordered_task(12, max_reference_cells=20_000, inference="lattice")  # 12 x 2,048 chunks of one node
    assert "lattice of done-subtask sets: it would have 24,576 nodes, past the budget of 20,000 cells" in str(
        info.value
    )
    with pytest.raises(TaskFileError) as info:
        unordered_task(20)  # 20 x 2^19 chunks
    msg = str(info.value)
    assert "at least 1,114,112 chunks, past the 1,000,000 it builds at most" in msg  # bounded up to 17 of them
    assert "2,432,902,008,176,640,000 plans, more than the limit of 100,000" in msg and len(msg) < 450


def test_a_plan_is_made_from_an_order_or_drawn_without_listing_the_library(desktop: Task) -> None:
    for p in desktop.plans:
        assert plan_of(desktop, p.subtasks, p.index) == p
    for order, words in (
        ((CPU, SYS, "nope"), "unknown subtasks ['nope']"),
        ((CPU, SYS), "not every subtask exactly once"),
        ((CPU, SYS, SYS), "not every subtask exactly once"),
    ):
        with pytest.raises(ConfigError, match=re.escape(words)):
            plan_of(desktop, order)
    chained = precedence_task()  # s0 and s1 before s2
    with pytest.raises(ConfigError, match="s2 comes before s1, which must precede it"):
        plan_of(chained, ["s0", "s2", "s1", "s3", "s4", "s5"])
    big = unordered_task(12, [("s3", "s0"), ("s0", "s7")])
    assert big.uses_lattice
    drawn = {random_plan(big, np.random.default_rng(seed)).name for seed in range(20)}
    assert len(drawn) == 20  # 12! / 6 orders: twenty different ones
    for name in drawn:
        order = name.split(">")
        assert sorted(order) == sorted(s.name for s in big.subtasks)
        assert order.index("s3") < order.index("s0") < order.index("s7")
    plan = random_plan(big, np.random.default_rng(0))
    assert plan == random_plan(big, np.random.default_rng(0)) and plan.index == -1
    assert plan.human_actions == tuple(f"a{s[1:]}" for s in plan.subtasks)


@pytest.mark.parametrize("rate", [None, 10.0])
def test_the_lattice_is_counted_as_built(rate: float | None) -> None:
    """lattice_size gives the chunks and nodes that ReferenceLattice.build makes, on tasks with precedence,
    independent groups and subtasks of several steps; with a limit it stops past it, marked inexact."""
    from workmate.recognition.lattice import ReferenceLattice

    doc = unordered_doc_with_durations(5, 2)
    doc["precedence"] = [["mount_part_0", "mount_part_1"], ["mount_part_0", "mount_part_2"]]
    for task in (task_from_dict(doc), load_task("desktop_assembly"), precedence_task(), unordered_task(7)):
        if rate is not None and task.actions[next(iter(task.actions))].duration is None:
            continue
        lat = ReferenceLattice.build(task, rate)
        size = lattice_size(task, rate)
        assert (size.chunks, size.nodes, size.exact) == (lat.n_chunks, lat.n_nodes, True), task.name
        if lat.n_chunks > 4:
            cut = lattice_size(task, rate, limit=4)
            assert not cut.exact and cut.chunks > 4


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 10), st.sets(st.tuples(st.integers(0, 9), st.integers(0, 9)), max_size=20))
def test_the_lattice_bound_never_passes_the_count(n: int, edges: set[tuple[int, int]]) -> None:
    """The antichain bound that refuses a task far past the chunk budget without a walk is below the lattice's
    true chunk count, for any precedence (any DAG, any independent groups)."""
    from workmate.task.plans import _chunks_bound, _components, _levels

    succ: list[list[int]] = [[] for _ in range(n)]
    pred: list[list[int]] = [[] for _ in range(n)]
    for a, b in sorted({(min(a, b), max(a, b)) for a, b in edges if a != b and max(a, b) < n}):
        succ[a].append(b)
        pred[b].append(a)
    groups = _components(n, succ)
    sets, chunks = 1, 0
    for comp in groups:
        levels = list(_levels(comp, succ, pred))
        c_sets = sum(len(level) for level in levels)
        c_chunks = sum(len(avail) for level in levels for _, avail in level.values())  # type: ignore[arg-type]
        chunks, sets = chunks * c_sets + c_chunks * sets, sets * c_sets
    assert 0 < _chunks_bound(groups, pred, 10**9) <= chunks
    assert _chunks_bound(groups, pred, 0) <= chunks  # stopping early still bounds from below


def test_max_plans_must_be_positive(tmp_path: Path) -> None:
    exc = load_error(write_doc(tmp_path, unordered_doc(2, max_plans=0)))
    assert exc.field == "max_plans"
    assert "positive integer, got 0" in str(exc)


def test_max_plans_equal_to_count_is_allowed() -> None:
    assert len(unordered_task(4, max_plans=24).plans) == 24


def test_unknown_top_level_field(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d.update(precedance=[["mount_part", "place_lid"]]))
    assert exc.field == "precedance"
    msg = str(exc)
    assert "allowed fields:" in msg
    allowed = msg.split("allowed fields:", 1)[1]
    for fld in ("name", "description", "motions", "objects", "actions", "robot_actions", "subtasks", "precedence"):
        assert fld in allowed
    assert "max_plans" in allowed


def test_typo_of_a_required_top_level_field(tmp_path: Path) -> None:
    def edit(d: dict[str, Any]) -> None:
        d["subtask"] = d.pop("subtasks")

    exc = doc_error(tmp_path, edit)
    assert "subtask" in str(exc)
    assert "allowed fields:" in str(exc)
    assert "'subtask'" in str(exc)


def test_unknown_field_in_an_action(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d["actions"]["fetch_lid"].update(colour="red"))
    assert exc.field == "actions.fetch_lid.colour"
    assert "unknown field 'colour'; allowed fields: motion, object, description, duration" in str(exc)


def test_missing_required_field(tmp_path: Path) -> None:
    def edit(d: dict[str, Any]) -> None:
        del d["objects"]

    exc = doc_error(tmp_path, edit)
    assert exc.field == "objects"
    assert "required field 'objects' is missing" in str(exc)


def test_wrong_type(tmp_path: Path) -> None:
    exc = doc_error(tmp_path, lambda d: d["subtasks"]["place_lid"].update(steps="fetch_lid"))
    assert exc.field == "subtasks.place_lid.steps"
    assert "list" in str(exc) and "'fetch_lid'" in str(exc)


@pytest.mark.parametrize("text", ["name: [unclosed\n", "name: t\n  motions: [a]\n bad indent: 1\n", "a: b: c\n"])
def test_invalid_yaml(tmp_path: Path, text: str) -> None:
    exc = load_error(write_text(tmp_path, text))
    assert exc.field == "(yaml)"
    assert "not valid YAML" in str(exc)
    assert "line" in str(exc)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.yaml"
    exc = load_error(path)
    assert exc.field == "(file)"
    assert "no such task file" in str(exc)
    assert "desktop_assembly, card_task" in str(exc)


def test_directory_is_not_a_task_file(tmp_path: Path) -> None:
    exc = load_error(tmp_path)
    assert exc.field == "(file)"


@pytest.mark.parametrize(("text", "kind"), [("- a\n- b\n", "list"), ("just a string\n", "str"), ("", "NoneType")])
def test_top_level_not_a_mapping(tmp_path: Path, text: str, kind: str) -> None:
    exc = load_error(write_text(tmp_path, text))
    assert exc.field == "(top level)"
    assert "expected a mapping of task fields" in str(exc)
    assert f"got {kind}" in str(exc)


def test_task_from_dict_rejects_non_mapping() -> None:
    with pytest.raises(TaskFileError) as info:
        task_from_dict([1, 2], source="inline")
    assert str(info.value).startswith("inline: (top level): expected a mapping")


def test_file_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\u00e9\n".encode("latin-1"))
    exc = load_error(path)
    assert exc.field == "(file)"


# -- the same rules for tasks built in Python ---------------------------------------------------------------


def test_python_task_checked_like_a_file() -> None:
    with pytest.raises(TaskFileError) as info:
        Task(
            name="py",
            motions=("m",),
            objects=("o",),
            actions={"a": Action("a", "x", "o")},
            subtasks=(Subtask("s", (Step("a"),)),),
        )
    assert str(info.value) == "<python>: actions.a.motion: unknown motion 'x'; allowed motions: m"


def test_python_task_key_must_match_name() -> None:
    with pytest.raises(TaskFileError) as info:
        Task(
            name="py",
            motions=("m",),
            objects=("o",),
            actions={"a": Action("b", "m", "o")},
            subtasks=(Subtask("s", (Step("a"),)),),
        )
    assert info.value.field == "actions.a"
    assert "'a'" in str(info.value) and "'b'" in str(info.value)


def test_python_task_needs_a_name() -> None:
    with pytest.raises(TaskFileError) as info:
        Task(
            name="",
            motions=("m",),
            objects=("o",),
            actions={"a": Action("a", "m", "o")},
            subtasks=(Subtask("s", (Step("a"),)),),
        )
    assert info.value.field == "name"


def test_plan_is_a_value() -> None:
    plan = Plan(index=2, subtasks=("x",), steps=(Step("a", "r"), Step("b")))
    assert plan.name == "P3"
    assert plan.human_actions == ("a", "b")
    assert plan.robot_actions == ("r",)


# -- strict types and bounded values ------------------------------------------------------------------------


def _set_action(key: str, value: Any) -> Any:
    return lambda d: d["actions"]["fetch_part"].update({key: value})


@pytest.mark.parametrize(
    ("edit", "fld", "words"),
    [
        (lambda d: d.update(max_plans=True), "max_plans", ["valid integer", "True, a bool"]),
        (lambda d: d.update(max_plans="5000"), "max_plans", ["valid integer", "'5000', a str"]),
        (lambda d: d.update(max_plans=5000.0), "max_plans", ["valid integer", "5000.0"]),
        (lambda d: d.update(max_reference_cells=False), "max_reference_cells", ["valid integer", "False, a bool"]),
        (_set_action("duration", "2.5"), "actions.fetch_part.duration", ["valid number", "'2.5', a str"]),
        (_set_action("duration", True), "actions.fetch_part.duration", ["valid number", "True, a bool"]),
        (_set_action("duration", float("nan")), "actions.fetch_part.duration", ["finite number"]),
        (_set_action("duration", float("inf")), "actions.fetch_part.duration", ["finite number"]),
        (_set_action("motion", 7), "actions.fetch_part.motion", ["valid string", "7"]),
        (lambda d: d.update(name=12), "name", ["valid string", "12"]),
        (lambda d: d.update(motions="fetching"), "motions", ["valid list", "'fetching', a str"]),
        (lambda d: d.update(objects=["part", "lid", 3]), "objects[2]", ["valid string", "3"]),
        (lambda d: d["subtasks"]["place_lid"].update(steps=[1.5]), "subtasks.place_lid.steps[0]", ["a step is"]),
        (lambda d: d.update(precedence=[["mount_part", 2]]), "precedence[0][1]", ["valid string"]),
        (lambda d: d["actions"].update({5: {"motion": "fetching", "object": "tool"}}), "actions.5", ["key"]),
    ],
)
def test_types_are_strict(tmp_path: Path, edit: Any, fld: str, words: list[str]) -> None:
    """No conversion: a bool or a string is no number, a number no name (plain pydantic would take them)."""
    exc = doc_error(tmp_path, edit)
    assert exc.field == fld, str(exc)
    for w in words:
        assert w in str(exc), str(exc)


@pytest.mark.parametrize("duration", [1e308, 1e8, 601.0, 0.0, -2.0, 0.005])
def test_durations_are_bounded_with_the_range_named(tmp_path: Path, duration: float) -> None:
    exc = doc_error(tmp_path, _set_action("duration", duration))
    assert exc.field == "actions.fetch_part.duration"
    assert "[0.01, 600] s" in str(exc) and f"got {duration!r}" in str(exc)


def test_durations_at_the_bounds_are_fine(tmp_path: Path) -> None:
    for d in (0.01, 600, 2.5):
        doc = copy.deepcopy(VALID_DOC)
        for a in doc["actions"].values():
            a["duration"] = d
        assert load_task(write_doc(tmp_path, doc)).actions["fetch_part"].duration == d


def test_a_python_task_is_bounded_too() -> None:
    with pytest.raises(TaskFileError, match=r"actions\.a\.duration: must be a number of seconds, got '2.5'"):
        Task("t", ("m",), ("o",), {"a": Action("a", "m", "o", duration="2.5")}, (Subtask("s", (Step("a"),)),))  # type: ignore[arg-type]
    with pytest.raises(TaskFileError, match=r"max_plans: must be a positive integer, got True"):
        Task("t", ("m",), ("o",), {"a": Action("a", "m", "o")}, (Subtask("s", (Step("a"),)),), max_plans=True)


@pytest.mark.parametrize(
    ("fld", "value", "allowed"),
    [
        ("max_plans", 10**9 + 1, "1 to 1,000,000,000"),
        ("max_plans", -5, "1 to 1,000,000,000"),
        ("max_reference_cells", 0, "1 to 100,000,000,000"),
        ("max_reference_cells", 10**12, "1 to 100,000,000,000"),
    ],
)
def test_limits_are_bounded(tmp_path: Path, fld: str, value: int, allowed: str) -> None:
    exc = doc_error(tmp_path, lambda d: d.update({fld: value}))
    assert exc.field == fld and "must be a positive integer" in str(exc) and allowed in str(exc)


@pytest.mark.parametrize(
    ("edit", "fld", "words"),
    [
        (lambda d: d.update(name="   "), "name", ["empty or blank"]),
        (lambda d: d.update(motions=["fetching", "screwing", "x" * 101]), "motions[2]", ["at most 100 characters"]),
        (lambda d: d.update(objects=["part", "lid", "tool", "tab\there"]), "objects[3]", ["printable", "U+0009"]),
        (lambda d: d["subtasks"].update({"": {"steps": ["fetch_lid"]}}), "subtasks", ["empty"]),
    ],
)
def test_names_are_printable_and_short(tmp_path: Path, edit: Any, fld: str, words: list[str]) -> None:
    exc = doc_error(tmp_path, edit)
    assert exc.field == fld, str(exc)
    for w in words:
        assert w in str(exc), str(exc)


def test_messages_about_long_lists_stay_short() -> None:
    n = 5000
    objects = tuple(f"object_{i}" for i in range(n))
    with pytest.raises(TaskFileError) as info:
        Task("t", ("m",), objects, {"a": Action("a", "m", "nowhere")}, (Subtask("s", (Step("a"),)),))
    msg = str(info.value)
    assert "unknown object 'nowhere'" in msg and f"and {n - 20:,} more" in msg and len(msg) < 600
    subtasks = tuple(Subtask(f"s{i}", (Step("a"),)) for i in range(n))
    cycle = tuple((f"s{i}", f"s{i + 1}") for i in range(n - 1)) + ((f"s{n - 1}", "s0"),)
    with pytest.raises(TaskFileError) as info:
        Task("t", ("m",), ("o",), {"a": Action("a", "m", "o")}, subtasks, precedence=cycle)
    msg = str(info.value)
    assert info.value.field == "precedence" and f"({n:,} subtasks)" in msg and len(msg) < 300


# -- user-sized structures: no recursion, linear time -------------------------------------------------------


def chain_doc(n: int, steps_per_subtask: int = 1, duration: float | None = 2.0) -> dict[str, Any]:
    """``n`` subtasks in one chain, each with its own actions (and a duration when given)."""
    motions = ["fetching", "screwing", "checking"][:steps_per_subtask]
    actions: dict[str, Any] = {}
    for i in range(n):
        for m in motions:
            actions[f"{m}_{i}"] = {"motion": m, "object": f"o{i}"} | (
                {} if duration is None else {"duration": duration}
            )
    return {
        "name": f"chain_{n}",
        "motions": motions,
        "objects": [f"o{i}" for i in range(n)],
        "actions": actions,
        "subtasks": {f"s{i}": {"steps": [f"{m}_{i}" for m in motions]} for i in range(n)},
        "precedence": [[f"s{i}", f"s{i + 1}"] for i in range(n - 1)],
    }


def test_a_chain_of_10000_subtasks_loads_from_a_file(tmp_path: Path) -> None:
    """Past Python's recursion limit: counting, enumerating and costing the plans are iterative."""
    path = write_text(tmp_path, json.dumps(chain_doc(10_000), indent=1))  # JSON is YAML, and quick to write
    start = time.perf_counter()
    task = load_task(path)
    assert len(task.subtasks) == 10_000 and count_plans(task) == 1
    (plan,) = task.plans
    assert plan.subtasks == tuple(f"s{i}" for i in range(10_000))
    ref = task.library.reference(10.0)
    assert ref.motion.shape == (1, 200_000)  # 10,000 actions of 2 s at 10 Hz
    assert time.perf_counter() - start < 5.0


def test_a_reversed_chain_and_a_chain_with_branches_enumerate_in_order() -> None:
    n = 2000
    reverse = [(f"s{i + 1}", f"s{i}") for i in range(n - 1)]
    task = unordered_task(n, reverse)
    assert task.plans[0].subtasks == tuple(f"s{i}" for i in reversed(range(n)))
    # a chain with two free subtasks hanging off its end: (n - 2) fixed, then the 2 in either order
    chain = [(f"s{i}", f"s{i + 1}") for i in range(n - 3)] + [(f"s{n - 3}", f"s{n - 2}"), (f"s{n - 3}", f"s{n - 1}")]
    task = unordered_task(n, chain)
    assert count_plans(task) == 2 and [p.subtasks[-2:] for p in task.plans] == [
        (f"s{n - 2}", f"s{n - 1}"),
        (f"s{n - 1}", f"s{n - 2}"),
    ]


def test_huge_libraries_are_refused_fast_with_short_messages() -> None:
    start = time.perf_counter()
    with pytest.raises(TaskFileError) as info:
        unordered_task(10_000)  # 10,000! plans: a number of 35,660 digits
    assert "more than 10^30 plans" in str(info.value) and len(str(info.value)) < 300
    # one group that admits 20! orders: counting stops as soon as the count is past the limit
    fan = [("s0", f"s{i}") for i in range(1, 21)]
    with pytest.raises(TaskFileError) as info:
        unordered_task(21, fan)
    assert "at least" in str(info.value) and "limit of 100,000" in str(info.value)
    assert time.perf_counter() - start < 2.0


def test_plan_count_with_a_limit_is_exact_below_it() -> None:
    task = unordered_task(6, [("s0", "s1"), ("s1", "s2"), ("s3", "s2")])
    exact = count_plans(task)
    assert plan_count(task, limit=10**6) == PlanCount(exact, True)
    assert plan_count(task, limit=exact) == PlanCount(exact, True)
    low = plan_count(task, limit=3)
    assert low.value > 3 and low.value <= exact  # past the limit: a lower bound
    assert count_plans(task) == len(brute_force_orders(6, [(0, 1), (1, 2), (3, 2)]))


# -- what a plan library costs ------------------------------------------------------------------------------


def unordered_doc_with_durations(n: int, actions_per_subtask: int = 3, duration: float = 4.0) -> dict[str, Any]:
    motions = ["fetching", "receiving", "screwing"][:actions_per_subtask]
    objects = [f"part_{i}" for i in range(n)]
    return {
        "name": f"unordered_{n}x{actions_per_subtask}",
        "motions": motions,
        "objects": objects,
        "actions": {f"{m}_{o}": {"motion": m, "object": o, "duration": duration} for o in objects for m in motions},
        "subtasks": {f"mount_{o}": {"steps": [f"{m}_{o}" for m in motions]} for o in objects},
        "max_plans": math.factorial(n),
    }


def test_the_admission_rate_is_the_recognizers_default() -> None:
    from workmate.recognition import recognizer

    assert ADMISSION_REFERENCE_RATE_HZ == recognizer.DEFAULT_REFERENCE_RATE_HZ


@pytest.mark.parametrize("rate", [None, 10.0, 30.0])
def test_the_cost_names_the_reference_that_will_be_built(desktop: Task, card: Task, rate: float | None) -> None:
    """The counted trie is the one built (chunks and nodes), and the dense cells the dense reference's."""
    from workmate.recognition.trie import library_trie

    tasks = [desktop, card, task_from_dict(unordered_doc_with_durations(4))]
    if rate is None:
        tasks.append(precedence_task())  # no durations: one element per action only
    for task in tasks:
        cost = library_cost(task, rate)
        ref = task.library.reference(rate)
        trie = library_trie(task.library, rate)
        assert (cost.plans.value, cost.reference_length) == ref.motion.shape
        assert cost.dense_cells == ref.motion.size and cost.plans.exact
        assert (cost.chunks, cost.cells) == (trie.n_chunks, trie.n_nodes) == tuple(trie_size(task, rate))
        assert cost.cells <= cost.dense_cells and cost.bytes >= cost.cells * 8  # a cost per node at least
    assert library_cost(desktop, 10.0).reference_length == 348  # 2 x 2.7 + 7.0 + ... at 10 Hz, by hand
    # 6 plans of 3 subtasks x 3 actions: 3 + 6 + 6 prefixes (chunks) of 3 elements each
    assert (library_cost(desktop, None).dense_cells, library_cost(desktop, None).cells) == (6 * 9, 15 * 3)


def precedence_task() -> Task:
    """Six one-step subtasks with two constraints (a trie that is not a full permutation tree)."""
    return unordered_task(6, precedence=[("s0", "s2"), ("s1", "s2")])


def test_the_memory_estimate_holds_for_a_real_run() -> None:
    """The estimate is within a factor of 1.5 of the measured peak (tracemalloc) of building the library and plan
    inference and a few frames, on 720 plans at 10 Hz and on 40,320 plans with one element per action."""
    import tracemalloc

    from workmate.recognition.plan_inference import PlanInference, PlanInferenceConfig

    # the compiled kernel loads once per process (some MB of its own, not the library's): load it first
    PlanInference(task_from_dict(unordered_doc_with_durations(2))).step_code((0, 0))
    for n, rate in ((6, 10.0), (8, None)):
        task = task_from_dict(unordered_doc_with_durations(n))
        cost = library_cost(task, rate)
        tracemalloc.start()
        try:
            pi = PlanInference(task, PlanInferenceConfig(reference_rate_hz=rate))
            rng = np.random.default_rng(0)
            codes = [task.encode(a) for a in task.actions]
            for k in range(5):
                p = rng.random(len(task.objects))
                pi.step_code(codes[k], p / p.sum())  # the closed loop's (expected-cost) step
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert cost.bytes / 1.5 < peak < cost.bytes * 1.5, (n, peak, cost)


def test_a_library_past_the_budget_is_refused_naming_the_figures(tmp_path: Path) -> None:
    doc = unordered_doc_with_durations(9)  # 362,880 plans x 108 s of actions at 10 Hz
    doc["max_plans"] = 400_000
    doc["inference"] = "plans"  # by default it would go to the lattice
    start = time.perf_counter()
    exc = load_error(write_doc(tmp_path, doc))
    assert time.perf_counter() - start < 1.0  # estimated, not built
    msg = str(exc)
    assert exc.field == "subtasks"
    for part in (
        "362,880 plans x 1,080 reference elements (time-expanded at 10 Hz): 118 M cells in the prefix trie",
        "about 1.46 GB",
        "ms per frame",
        "past the budget of 15,000,000 cells (the default)",
        "raise max_reference_cells in the task file",
    ):
        assert part in msg, msg
    # without durations the recognizer can only use one element per action: 986,409 prefixes of 3 actions
    for a in doc["actions"].values():
        del a["duration"]
    task = load_task(write_doc(tmp_path, doc))
    assert library_cost(task, None).cells == 3 * 986_409 and task.max_plans == 400_000
    del doc["inference"]
    for a in doc["actions"].values():
        a["duration"] = 4.0
    assert load_task(write_doc(tmp_path, doc)).uses_lattice


def test_the_benchmarks_generated_tasks_load() -> None:
    """benchmarks/run.py's tasks (up to 9 x 3, 362,880 plans) load with their own max_plans; 8 x 3 at 10 Hz
    (13.2 M cells) is within the default budget."""
    doc = unordered_doc_with_durations(7)
    for a in doc["actions"].values():
        del a["duration"]
    assert len(task_from_dict(doc).plans) == 5040
    assert library_cost(task_from_dict(unordered_doc_with_durations(8)), 10.0).cells == 13_152_000


def test_a_reference_at_another_rate_is_held_to_the_budget() -> None:
    """The dense reference holds plans x length cells: held to the task's budget, naming the trie engine."""
    task = task_from_dict(unordered_doc_with_durations(6) | {"max_reference_cells": 2_000_000})
    with pytest.raises(ConfigError) as info:
        task.library.reference(60.0)
    msg = str(info.value)
    assert "720 plans x 4,320 elements = 3.11 M cells" in msg and "max_reference_cells" in msg and "trie" in msg
    assert task.library.reference(20.0).motion.shape == (720, 1440)


@pytest.mark.parametrize("rate", [0.0, -10.0, float("nan"), float("inf"), 1e9, True])
def test_reference_rates_are_bounded(desktop: Task, rate: float) -> None:
    with pytest.raises(ConfigError, match="reference rate must be a positive number of Hz up to 1000"):
        desktop.library.reference(rate)

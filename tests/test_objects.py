"""Target object filter: Bayes update, models from the task, Boltzmann likelihood, robustness, behaviour."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workmate.errors import ArrayInputError, ConfigError, UnknownActionError
from workmate.recognition.objects import (
    ObjectFilter,
    ObjectFilterConfig,
    bayes_update,
    boltzmann_likelihood,
    boltzmann_values,
    default_reaching,
    motion_candidates,
    motion_model,
    transition_matrix,
)
from workmate.task import load_task, task_from_dict

DESKTOP = load_task("desktop_assembly")
CARD = load_task("card_task")
OBJ = DESKTOP.object_index

#: A table-top layout of the desktop assembly objects (m, world frame).
LAYOUT: dict[str, list[float]] = {
    "cpu_fan": [0.5, 0.25, 0.0],
    "system_fan": [0.5, -0.25, 0.0],
    "screwdriver_a": [0.0, 0.6, 0.0],
    "screwdriver_b": [0.1, 0.6, 0.0],
    "scissors": [-0.2, 0.5, 0.0],
    "cables": [0.3, 0.4, 0.0],
    "tape": [-0.3, 0.3, 0.0],
}


def one_hot(motion: str) -> np.ndarray:
    q = np.zeros(len(DESKTOP.motions))
    q[DESKTOP.motion_index[motion]] = 1.0
    return q


def assert_distribution(p: np.ndarray, n: int) -> None:
    assert p.shape == (n,)
    assert np.all(np.isfinite(p)) and np.all(p >= 0)
    assert p.sum() == pytest.approx(1.0, abs=1e-12)


# -- bayes_update -------------------------------------------------------------------------------------------------
def test_bayes_update_reference_values() -> None:
    # [0.5, 0.3, 0.2] * [0.2, 0.5, 1.0] = [0.1, 0.15, 0.2], sum 0.45
    post = bayes_update([0.5, 0.3, 0.2], [0.2, 0.5, 1.0])
    np.testing.assert_allclose(post, [2 / 9, 1 / 3, 4 / 9], rtol=1e-12)
    # an unnormalized prior is normalized first; a scaled likelihood gives the same posterior
    np.testing.assert_allclose(bayes_update([5, 3, 2], [2e-300, 5e-300, 1e-299]), post, rtol=1e-12)


@pytest.mark.parametrize("likelihood", [[0.0, 0.0, 0.0], [np.nan, 1.0, 1.0], [np.inf, 1.0, 0.0], [-1.0, 1.0, 1.0]])
def test_bayes_update_falls_back_to_the_prior(likelihood: list[float]) -> None:
    np.testing.assert_allclose(bayes_update([2.0, 1.0, 1.0], likelihood), [0.5, 0.25, 0.25])


def test_bayes_update_disjoint_supports_keep_the_prior_and_bad_prior_is_uniform() -> None:
    np.testing.assert_allclose(bayes_update([1.0, 0.0], [0.0, 1.0]), [1.0, 0.0])
    np.testing.assert_allclose(bayes_update([0.0, 0.0], [1.0, 3.0]), [0.25, 0.75])
    with pytest.raises(ArrayInputError, match="same non-zero length"):
        bayes_update([0.5, 0.5], [1.0, 1.0, 1.0])


non_negative = st.one_of(st.floats(min_value=0.0), st.sampled_from([0.0, 5e-324, 1e308, np.nan]))


@settings(max_examples=200, deadline=None)
@given(
    pairs=st.lists(
        st.tuples(non_negative, non_negative),
        min_size=1,
        max_size=10,
    )
)
def test_bayes_update_is_a_distribution_for_any_non_negative_input(pairs: list[tuple[float, float]]) -> None:
    prior, lik = (np.array(x) for x in zip(*pairs, strict=True))
    assert_distribution(bayes_update(prior, lik), len(pairs))


# -- models derived from the task ---------------------------------------------------------------------------------
def test_candidates_come_from_the_task_actions() -> None:
    c = motion_candidates(DESKTOP)
    got = {m: {o for o in DESKTOP.objects if c[DESKTOP.motion_index[m], OBJ[o]]} for m in DESKTOP.motions}
    assert got == {
        "fetching": {"cpu_fan", "system_fan"},
        "receiving": {"screwdriver_a", "screwdriver_b", "scissors"},
        "screwing": {"cpu_fan", "system_fan"},
        "taping": {"cables"},
        "cutting": {"tape"},
    }


def test_default_reaching_motions_from_names() -> None:
    assert default_reaching(DESKTOP.motions) == ("fetching", "receiving")
    assert default_reaching(CARD.motions) == ("taking", "bringing_back")
    assert default_reaching(["reach-to-grasp", "pick up", "screwing", "taping", "stacking"]) == (
        "reach-to-grasp",
        "pick up",
    )
    assert ObjectFilter(DESKTOP).reaching == ("fetching", "receiving")
    assert ObjectFilter(DESKTOP, ObjectFilterConfig(reaching=("screwing",))).reaching == ("screwing",)


@pytest.mark.parametrize("m_prev", [None, 0, 2, 4])
def test_motion_model_is_a_distribution_over_motions(m_prev: int | None) -> None:
    c = motion_candidates(DESKTOP)
    p = motion_model(c, 0.01, 0.8, m_prev)
    np.testing.assert_allclose(p.sum(axis=0), 1.0)
    # neutral persistence: 1 - eps shared by the motions acting on the object, eps by the others
    p0 = motion_model(c, 0.01, 0.5, m_prev)
    cables = p0[:, OBJ["cables"]]
    assert cables[DESKTOP.motion_index["taping"]] == pytest.approx(0.99)
    assert cables[DESKTOP.motion_index["fetching"]] == pytest.approx(0.01 / 4)
    assert p0[DESKTOP.motion_index["fetching"], OBJ["cpu_fan"]] == pytest.approx(0.99 / 2)


def test_motion_persistence_favours_continuing() -> None:
    c = motion_candidates(DESKTOP)
    f = DESKTOP.motion_index["fetching"]
    sticky = motion_model(c, 0.01, 0.9, f)
    neutral = motion_model(c, 0.01, 0.5, f)
    assert sticky[f, OBJ["cpu_fan"]] > neutral[f, OBJ["cpu_fan"]]
    # compatibility still orders the objects
    assert sticky[f, OBJ["cpu_fan"]] > 10 * sticky[f, OBJ["cables"]]


@pytest.mark.parametrize("m_prev", [None, *range(len(DESKTOP.motions))])
def test_transition_rows_sum_to_one(m_prev: int | None) -> None:
    c = motion_candidates(DESKTOP)
    T = transition_matrix(c, 0.95, 0.2, m_prev)
    assert T.shape == (7, 7) and np.all(T > 0)
    np.testing.assert_allclose(T.sum(axis=1), 1.0)
    assert np.all(np.diag(T) >= 0.95)


def test_transition_moves_to_the_previous_motions_candidates() -> None:
    T = transition_matrix(motion_candidates(DESKTOP), 0.9, 0.2, DESKTOP.motion_index["fetching"])
    row = T[OBJ["tape"]]
    # leaving the tape: 0.1 * (0.2/7 + 0.8/2) to each fan, 0.1 * 0.2/7 to the other objects
    assert row[OBJ["system_fan"]] == pytest.approx(0.1 * (0.2 / 7 + 0.4))
    assert row[OBJ["scissors"]] == pytest.approx(0.1 * 0.2 / 7)


# -- Boltzmann term -----------------------------------------------------------------------------------------------
def test_boltzmann_values_by_hand() -> None:
    p_objects = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    reaching = np.array([True, False])
    v = boltzmann_values(np.zeros(3), np.array([0.5, 0.0, 0.0]), p_objects, reaching, d0=0.1, v0=0.5, w_v=2.0)
    # reaching: -d/d0 + w_v (v.u)/v0 = -10 + 2 * 1 for the first, -20 + 0 for the second; in place: -d/d0
    np.testing.assert_allclose(v, [[-8.0, -20.0], [-10.0, -20.0]])


def test_wrist_on_an_object_with_zero_velocity_is_finite() -> None:
    p_objects = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    v = boltzmann_values(np.array([1.0, 2.0, 3.0]), np.zeros(3), p_objects, np.array([True]), 0.1, 0.5, 2.0)
    assert np.all(np.isfinite(v)) and v[0, 0] == 0.0
    lik = boltzmann_likelihood(v, 0.5, np.array([True, True]))
    np.testing.assert_allclose(lik.sum(axis=1), 1.0)
    assert lik[0, 0] > lik[0, 1]


def test_boltzmann_likelihood_flat_for_unobserved_and_nan() -> None:
    values = np.array([[0.0, -2.0, np.nan, 5.0]])
    lik = boltzmann_likelihood(values, 1.0, np.array([True, True, True, False]))
    # objects 2 (NaN) and 3 (unobserved) get 1/4; objects 0 and 1 share the rest 2/4 by softmax
    np.testing.assert_allclose(lik[0, 2:], 0.25)
    np.testing.assert_allclose(lik[0, :2], 0.5 * np.exp([0.0, -2.0]) / np.exp([0.0, -2.0]).sum())
    np.testing.assert_allclose(boltzmann_likelihood(values, 1.0, np.zeros(4, dtype=bool)), 0.25)


# -- the filter: robustness ---------------------------------------------------------------------------------------
finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)
coords = st.lists(finite_or_not, min_size=3, max_size=3)
vec3 = st.one_of(st.none(), st.lists(finite_or_not, min_size=3, max_size=3), st.just([1e300, -1e300, 1e300]))


@settings(max_examples=150, deadline=None)
@given(
    frames=st.lists(
        st.tuples(
            st.lists(st.one_of(finite_or_not, st.floats(0.0, 1.0)), min_size=5, max_size=5),
            vec3,
            vec3,
            st.dictionaries(
                st.sampled_from([*DESKTOP.objects, "table"]), st.lists(finite_or_not, min_size=3, max_size=3)
            ),
        ),
        min_size=1,
        max_size=8,
    ),
    beta=st.floats(0.0, 1e3),
    stickiness=st.floats(0.0, 0.999),
    eps=st.floats(0.0, 0.999),
    motion_stickiness=st.floats(0.001, 0.999),
    switch_floor=st.floats(0.0, 1.0),
)
def test_posterior_is_a_distribution_for_any_input(
    frames: list[tuple[list[float], Any, Any, dict[str, list[float]]]],
    beta: float,
    stickiness: float,
    eps: float,
    motion_stickiness: float,
    switch_floor: float,
) -> None:
    cfg = ObjectFilterConfig(
        beta=beta, stickiness=stickiness, eps=eps, motion_stickiness=motion_stickiness, switch_floor=switch_floor
    )
    f = ObjectFilter(DESKTOP, cfg)
    for q, wrist, vel, positions in frames:
        est = f.step(q, wrist, vel, positions)
        assert_distribution(est.posterior, 7)
        assert est.object == DESKTOP.objects[est.best] and est.probability == est.posterior.max()


@pytest.mark.parametrize(
    ("wrist", "velocity"),
    [
        (LAYOUT["cables"], [0.0, 0.0, 0.0]),  # exactly on an object, at rest
        ([np.nan, 0.0, 0.0], [0.0, 0.0, 0.0]),
        ([1e308, -1e308, 1e308], [1e308, 1e308, -1e308]),
        ([1e6, 1e6, 1e6], [np.inf, 0.0, 0.0]),
        (None, None),
    ],
)
@pytest.mark.parametrize("q", [np.zeros(5), np.full(5, np.nan), one_hot("taping"), np.full(5, 1e308)])
def test_edge_inputs_give_a_distribution(wrist: Any, velocity: Any, q: np.ndarray) -> None:
    f = ObjectFilter(DESKTOP)
    for _ in range(3):
        est = f.step(q, wrist, velocity, LAYOUT)
        assert_distribution(est.posterior, 7)


def test_nan_wrist_and_zero_motion_posterior_are_reported_unused() -> None:
    est = ObjectFilter(DESKTOP).step(np.zeros(5), [np.nan, 0.0, 0.0], None, LAYOUT)
    assert not est.boltzmann_used and not est.motion_used
    np.testing.assert_allclose(est.posterior, 1 / 7)
    est = ObjectFilter(DESKTOP).step("taping", [0.0, 0.0, 0.0], None, LAYOUT)
    assert est.boltzmann_used and est.motion_used


def test_missing_and_unknown_objects_are_reported() -> None:
    positions = {"cpu_fan": [0.5, 0.25, 0.0], "system_fan": [np.nan, 0.0, 0.0], "table": [0.0, 0.0, 0.0]}
    est = ObjectFilter(DESKTOP).step("screwing", [0.5, 0.2, 0.0], None, positions)
    assert est.ignored == ("table",)
    assert est.unobserved == tuple(o for o in DESKTOP.objects if o != "cpu_fan")
    assert est.boltzmann_used
    # the one observed object gets no advantage from the Boltzmann term over the unobserved ones
    np.testing.assert_allclose(est.posterior[OBJ["cpu_fan"]], est.posterior[OBJ["system_fan"]])


def test_bad_inputs_raise() -> None:
    f = ObjectFilter(DESKTOP)
    with pytest.raises(UnknownActionError, match="allowed motions"):
        f.step("hammering", None, None, {})
    with pytest.raises(ArrayInputError, match=r"shape \(5,\)"):
        f.step(np.ones(4), None, None, {})
    with pytest.raises(ArrayInputError, match="wrist must have shape"):
        f.step("taping", [0.0, 0.0], None, {})
    with pytest.raises(ArrayInputError, match="position of 'cables'"):
        f.step("taping", None, None, {"cables": [0.0]})


# -- the filter: behaviour ----------------------------------------------------------------------------------------
def test_moving_toward_an_object_selects_it_among_the_fetching_candidates() -> None:
    target = np.array(LAYOUT["cpu_fan"])
    start = np.array([0.0, -0.1, 0.0])  # nearer the system fan
    cfg = ObjectFilterConfig()

    def run(config: ObjectFilterConfig, frames: int) -> list[float]:
        f = ObjectFilter(DESKTOP, config)
        w, share = start.copy(), []
        for _ in range(frames):
            v = 0.6 * (target - w) / np.linalg.norm(target - w)  # m/s, straight at the CPU fan
            p = f.step("fetching", w, v, LAYOUT).posterior
            share.append(p[OBJ["cpu_fan"]] / (p[OBJ["cpu_fan"]] + p[OBJ["system_fan"]]))
            w = w + v / 30.0
        return share

    share = run(cfg, 20)
    assert share[2] > 0.5 and all(s > 0.5 for s in share[2:])
    assert share[-1] > 0.95
    # without the velocity term the nearer system fan wins at first: the velocity term is what decides
    assert run(ObjectFilterConfig(w_v=0.0), 3)[-1] < 0.5


def test_in_place_motion_at_the_cables_gives_the_cables() -> None:
    f = ObjectFilter(DESKTOP)
    for _ in range(5):
        est = f.step("taping", LAYOUT["cables"], [0.0, 0.0, 0.0], LAYOUT)
    assert est.object == "cables" and est.probability > 0.95


def test_in_place_distance_separates_the_candidates_of_screwing() -> None:
    f = ObjectFilter(DESKTOP)
    q = 0.9 * one_hot("screwing") + 0.1 * one_hot("fetching")
    for _ in range(5):
        est = f.step(q, [0.5, -0.2, 0.05], None, LAYOUT)
    assert est.object == "system_fan" and est.probability > 0.9


def test_an_object_the_motion_cannot_act_on_gets_low_probability() -> None:
    f = ObjectFilter(DESKTOP)
    # the hand rests on the scissors, but the classifier is sure the person is fetching (a fan)
    for _ in range(10):
        est = f.step("fetching", LAYOUT["scissors"], [0.0, 0.0, 0.0], LAYOUT)
    assert est.posterior[OBJ["scissors"]] < 0.05
    assert est.object in {"cpu_fan", "system_fan"}
    f.reset()
    est = f.step("cutting", None, None, {})
    assert est.object == "tape"
    assert all(est.posterior[OBJ[o]] < 0.01 for o in DESKTOP.objects if o != "tape")


def test_stickiness_holds_the_estimate_through_ambiguous_frames() -> None:
    def run(stickiness: float) -> list[str]:
        f = ObjectFilter(DESKTOP, ObjectFilterConfig(stickiness=stickiness))
        for _ in range(5):
            f.step("screwing", LAYOUT["cpu_fan"], None, LAYOUT)
        # the wrist halfway between the fans, the classifier unsure: no evidence for either fan
        q = 0.5 * one_hot("screwing") + 0.5 * one_hot("fetching")
        return [f.step(q, [0.5, 0.0, 0.0], None, LAYOUT).object for _ in range(5)]

    assert run(0.95) == ["cpu_fan"] * 5
    f = ObjectFilter(DESKTOP, ObjectFilterConfig(stickiness=0.0))
    f.step("screwing", LAYOUT["cpu_fan"], None, LAYOUT)
    q = 0.5 * one_hot("screwing") + 0.5 * one_hot("fetching")
    p = f.step(q, [0.5, 0.0, 0.0], None, LAYOUT).posterior
    # without stickiness the belief forgets at once: the fans tie
    assert p[OBJ["cpu_fan"]] == pytest.approx(p[OBJ["system_fan"]])


def test_reset_forgets() -> None:
    f = ObjectFilter(DESKTOP)
    f.step("taping", LAYOUT["cables"], None, LAYOUT)
    f.reset()
    assert f.k == 0 and f.m_prev is None
    np.testing.assert_allclose(f.posterior, 1 / 7)


def test_card_task_take_scissors() -> None:
    positions = {o: [0.1 * i, 0.4, 0.0] for i, o in enumerate(CARD.objects)}
    f = ObjectFilter(CARD)
    w = np.array([0.4, 0.0, 0.0])
    target = np.array(positions["scissors"])
    for _ in range(15):
        v = 0.6 * (target - w) / np.linalg.norm(target - w)
        est = f.step("taking", w, v, positions)
        w = w + v / 30.0
    assert est.object == "scissors"


# -- configuration ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs",
    [
        {"beta": -1.0},
        {"beta": np.inf},
        {"d0": 0.0},
        {"v0": -0.5},
        {"v0": np.nan},
        {"w_v": -1.0},
        {"stickiness": 1.0},
        {"stickiness": -0.1},
        {"eps": 1.0},
        {"switch_floor": 1.5},
        {"motion_stickiness": 0.0},
        {"motion_stickiness": 1.0},
        {"reaching": "fetching"},
    ],
)
def test_bad_config_raises(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ConfigError):
        ObjectFilterConfig(**kwargs)


def test_reaching_override_must_name_task_motions() -> None:
    with pytest.raises(ConfigError, match="does not have"):
        ObjectFilter(DESKTOP, ObjectFilterConfig(reaching=("fetching", "hammering")))
    assert ObjectFilterConfig(reaching=["fetching"]).reaching == ("fetching",)  # type: ignore[arg-type]


def test_objects_and_motions_without_actions_stay_uniform_even_with_eps_zero() -> None:
    # "jig" is only touched by the robot and "waving" acts on nothing: both must stay well defined
    task = task_from_dict(
        {
            "name": "tiny",
            "motions": ["fetching", "waving"],
            "objects": ["part", "jig"],
            "actions": {"H1": {"motion": "fetching", "object": "part"}},
            "robot_actions": {"R1": {"motion": "delivering", "object": "jig"}},
            "subtasks": {"only": {"steps": ["H1"]}},
        }
    )
    c = motion_candidates(task)
    p = motion_model(c, 0.0, 0.5, None)
    np.testing.assert_allclose(p, [[1.0, 0.5], [0.0, 0.5]])
    np.testing.assert_allclose(transition_matrix(c, 0.5, 0.0, 1).sum(axis=1), 1.0)
    f = ObjectFilter(task, ObjectFilterConfig(eps=0.0))
    for q in ("fetching", "waving", [0.5, 0.5]):
        assert_distribution(f.step(q, [0.0, 0.0, 0.0], None, {"part": [0.1, 0.0, 0.0]}).posterior, 2)

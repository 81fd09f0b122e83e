"""Plan inference: posterior, best plans, corrected action, next robot actions."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workmate.errors import ConfigError, UnknownActionError
from workmate.recognition.plan_inference import PlanInference, PlanInferenceConfig, plan_posterior
from workmate.task import Task, load_task

DESKTOP = load_task("desktop_assembly")


def frames_of(actions: list[str], each: int = 10) -> list[str]:
    return [a for a in actions for _ in range(each)]


@settings(max_examples=60, deadline=None)
@given(
    seq=st.lists(
        st.tuples(st.sampled_from(DESKTOP.motions), st.sampled_from(DESKTOP.objects)), min_size=1, max_size=60
    ),
    beta=st.floats(0.0, 1e6),
    pattern=st.sampled_from(["asymmetric", "symmetric2"]),
    partial=st.sampled_from([0.0, 0.5, 1.0]),
    rate=st.sampled_from([None, 2.0]),
    prior=st.one_of(st.none(), st.lists(st.floats(0.0, 10.0), min_size=6, max_size=6).filter(lambda p: sum(p) > 0)),
)
def test_posterior_is_finite_and_sums_to_one_for_any_input(
    seq: list[tuple[str, str]],
    beta: float,
    pattern: str,
    partial: float,
    rate: float | None,
    prior: list[float] | None,
) -> None:
    cfg = PlanInferenceConfig(
        beta=beta,
        step_pattern=pattern,
        partial_cost=partial,
        reference_rate_hz=rate,
        prior=None if prior is None else tuple(prior),
    )
    pi = PlanInference(DESKTOP, cfg)
    for a in seq:
        est = pi.step(a)
        assert np.all(np.isfinite(est.posterior))
        assert est.posterior.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.all(est.posterior >= 0)
        assert est.posterior[est.best] == est.posterior.max()
        assert est.second is not None and est.second != est.best
        if prior is not None:
            assert np.all(est.posterior[np.array(prior) == 0] == 0)


def test_plan_posterior_is_stable_for_extreme_beta() -> None:
    p = plan_posterior(np.array([0.0, 0.5, 1.0]), 1e300, np.zeros(3))
    assert p.tolist() == [1.0, 0.0, 0.0]
    assert plan_posterior(np.array([0.3, 0.3]), 0.0, np.log(np.array([0.25, 0.75]))).tolist() == pytest.approx(
        [0.25, 0.75]
    )


@pytest.mark.parametrize("rate", [None, 10.0])
@pytest.mark.parametrize("pattern", ["asymmetric", "symmetric2"])
def test_each_plan_is_recognized_from_its_own_actions(rate: float | None, pattern: str) -> None:
    for plan in DESKTOP.plans:
        pi = PlanInference(DESKTOP, PlanInferenceConfig(reference_rate_hz=rate, step_pattern=pattern))
        ests = pi.run(frames_of(list(plan.human_actions), 45))
        assert ests[-1].best == plan.index
        assert ests[-1].distance[plan.index] == 0.0
        # every frame's best plan is consistent with what was done so far (the paper's PR correctness)
        for k, est in enumerate(ests):
            done = plan.human_actions[: k // 45 + 1]
            assert est.best in pi.library.consistent_plans(done)


def test_ties_go_to_the_lower_plan_index() -> None:
    pi = PlanInference(DESKTOP)
    est = pi.step("H1")  # P1 and P2 both start with H1
    assert est.distance[0] == est.distance[1] == 0.0
    assert (est.best, est.second) == (0, 1)
    assert est.posterior[0] == est.posterior[1]


def test_posterior_action_correction_repairs_a_misclassified_frame() -> None:
    pi = PlanInference(DESKTOP)
    pi.run(frames_of(["H1", "H2"], 20) + ["H3"] * 10)
    wrong = pi.step(("fetching", "cpu_fan"))  # screwing misread as fetching, object right
    assert wrong.corrected_action.name == "H3"
    assert pi.step("H3").corrected_action.name == "H3"


def test_the_threshold_can_be_passed_only_with_beta_above_one() -> None:
    # the paper's exp(-d) with a normalized d cannot make one of six plans reach 0.70
    seq = frames_of(list(DESKTOP.plans[3].human_actions), 30)
    paper = PlanInference(DESKTOP, PlanInferenceConfig(beta=1.0)).run(seq)
    assert max(e.best_probability for e in paper) < 0.7
    ours = PlanInference(DESKTOP).run(seq)
    assert ours[-1].best == 3 and ours[-1].best_probability > 0.7


def test_prior_shifts_the_posterior() -> None:
    prior = (1.0, 3.0, 1.0, 1.0, 1.0, 1.0)
    est = PlanInference(DESKTOP, PlanInferenceConfig(prior=prior)).step("H1")
    assert est.best == 1  # P2 shares H1 with P1 but has the larger prior
    assert est.posterior[1] == pytest.approx(3 * est.posterior[0])


def test_next_robot_actions_from_the_current_position() -> None:
    pi = PlanInference(DESKTOP)
    est = pi.run(frames_of(["H1", "H2", "H3", "H4"], 30))[-1]
    assert est.best == 0 and int(est.position[0]) == 3
    assert pi.next_robot_actions(est) == ("R2", "R3")
    assert pi.next_robot_actions(est, done=("R2",)) == ("R3",)
    # P2 (cpu, tape, system) matched at its own H4 position still needs R2
    assert pi.next_robot_actions(est, plan=1) == ("R2",)


def test_time_expanded_reference_reports_plan_steps() -> None:
    pi = PlanInference(DESKTOP, PlanInferenceConfig(reference_rate_hz=10.0))
    ref = pi.reference
    # H1 lasts 2.7 s nominally: 27 reference elements at 10 Hz
    assert int(np.sum(ref.step[0] == 0)) == 27
    assert int(ref.lengths[0]) == round(10 * sum(a.duration or 0 for a in DESKTOP.actions.values()))
    est = pi.run(frames_of(["H1", "H2"], 60))[-1]
    assert int(est.position[est.best]) == 1


def test_time_expanded_reference_needs_durations() -> None:
    task = Task(
        name="t",
        motions=("m",),
        objects=("o", "p"),
        actions={"a": _action("a", "m", "o"), "b": _action("b", "m", "p")},
        subtasks=(_subtask("s1", "a"), _subtask("s2", "b")),
    )
    with pytest.raises(ConfigError, match=r"nominal duration.*\['a', 'b'\]"):
        PlanInference(task, PlanInferenceConfig(reference_rate_hz=10.0))
    assert len(PlanInference(task).plans) == 2


def test_unknown_actions_raise_a_clear_error() -> None:
    pi = PlanInference(DESKTOP)
    with pytest.raises(UnknownActionError, match="no action 'H10'.*H1"):
        pi.step("H10")
    with pytest.raises(UnknownActionError, match="no motion 'welding'.*allowed motions"):
        pi.step(("welding", "cpu_fan"))
    with pytest.raises(UnknownActionError, match="no object 'hammer'.*allowed objects"):
        pi.step(("screwing", "hammer"))
    with pytest.raises(UnknownActionError, match="pair"):
        pi.step(42)  # type: ignore[arg-type]
    assert pi.k == 0  # nothing was consumed


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"beta": -1.0}, "beta"),
        ({"beta": float("nan")}, "beta"),
        ({"partial_cost": 1.5}, "partial_cost"),
        ({"prior": (0.0, 0.0)}, "prior"),
        ({"step_pattern": "symmetric1"}, "allowed: asymmetric, symmetric2"),
    ],
)
def test_bad_configuration_is_rejected(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        PlanInferenceConfig(**kwargs)  # type: ignore[arg-type]


def test_prior_must_have_one_weight_per_plan() -> None:
    with pytest.raises(ConfigError, match="3 weights but the task has 6 plans"):
        PlanInference(DESKTOP, PlanInferenceConfig(prior=(1.0, 1.0, 1.0)))


def _action(name: str, motion: str, obj: str):  # type: ignore[no-untyped-def]
    from workmate.task import Action

    return Action(name, motion, obj)


def _subtask(name: str, *actions: str):  # type: ignore[no-untyped-def]
    from workmate.task import Step, Subtask

    return Subtask(name, tuple(Step(a) for a in actions))


def test_step_code_accepts_unknown_as_minus_one_and_rejects_out_of_range() -> None:
    pi = PlanInference(DESKTOP)
    m, o = DESKTOP.encode("H1")
    known = pi.step_code((m, o))
    assert known.distance[0] == 0.0
    unknown = pi.step_code((-1, o))  # a motion this task does not have matches nothing
    assert unknown.distance[0] == pytest.approx(0.5)  # one of two frames mismatched
    with pytest.raises(UnknownActionError, match="outside task"):
        pi.step_code((len(DESKTOP.motions), 0))


@pytest.mark.parametrize("partial", [1.0, 0.5])
def test_expected_object_cost(partial: float) -> None:
    """With an object posterior, each frame costs its expectation: a one-hot posterior is the plain code, and a
    posterior split between two objects costs the mixture of their rows."""
    cfg = PlanInferenceConfig(partial_cost=partial)
    m = DESKTOP.motion_index["receiving"]
    a, b = DESKTOP.object_index["screwdriver_a"], DESKTOP.object_index["scissors"]
    n_o = len(DESKTOP.objects)
    one_hot = np.eye(n_o)[a]
    plain, soft = PlanInference(DESKTOP, cfg), PlanInference(DESKTOP, cfg)
    for _ in range(5):
        e1, e2 = plain.step_code((m, a)), soft.step_code((m, a), one_hot)
    np.testing.assert_allclose(e1.distance, e2.distance)
    mix = np.zeros(n_o)
    mix[[a, b]] = 0.5
    pi = PlanInference(DESKTOP, replace(cfg, engine="dense"))  # dense: one cost per (plan, element), as local_cost
    expected = 0.5 * pi.local_cost(("receiving", "screwdriver_a")) + 0.5 * pi.local_cost(("receiving", "scissors"))
    np.testing.assert_allclose(pi._expected_cost(m, mix), expected)
    with pytest.raises(ConfigError, match="object_posterior"):
        pi.step_code((m, a), np.full(n_o, np.nan))


def test_the_posterior_of_a_large_library_is_the_plain_formulas() -> None:
    """Past 1,024 plans the posterior sets exp of the logits below -746 to 0.0 directly (numpy's exp is slow on
    them): the same posterior and evidence, bit for bit, as the plain formulas; and exp is 0.0 there."""
    from workmate.recognition.plan_inference import _EXP_ZERO_BELOW, _posterior_and_evidence

    x = np.linspace(-800.0, -700.0, 400_001)
    assert (np.exp(x[x <= _EXP_ZERO_BELOW]) == 0.0).all()
    rng = np.random.default_rng(11)
    for n, spread in ((6, 5.0), (2000, 0.01), (5000, 0.2), (40_320, 0.19), (40_320, 2.0)):
        distance = rng.random(n) * spread
        log_prior = np.log(rng.dirichlet(np.ones(n)))
        beta = 6400.0
        logit = -beta * distance + log_prior
        top = float(np.max(logit))
        w = np.exp(logit - top)
        total = float(w.sum())
        post, evidence = _posterior_and_evidence(distance, beta, log_prior)
        assert np.array_equal(post, w / total) and evidence == top + float(np.log(total))

"""The online worker: waits for tools in the loop; re-simulation never changes what was already seen."""

from __future__ import annotations

import numpy as np
import pytest

from workmate.errors import ConfigError
from workmate.scene import load_scene
from workmate.sim import SUBJECTS, OnlineWorker
from workmate.sim.online import POSTURE_LOOKAHEAD
from workmate.task import load_task

TASK = load_task("desktop_assembly")
SCENE = load_scene("desktop_cell")


def make(seed: int = 3) -> OnlineWorker:
    return OnlineWorker(TASK, TASK.plans[0], SCENE, SUBJECTS[1], [seed, 1], time_limit=200.0)


def test_the_person_waits_until_the_robot_reports_the_tool() -> None:
    w = make()
    first = TASK.plans[0].steps[1]  # H2 receives screwdriver A
    assert first.needs is not None
    k = w.trial.actions_followed.index(first.action)
    t_reach = w.trial.timings[k].start
    assert w.waiting_for(t_reach + 0.5) == "screwdriver_a"
    t_report = t_reach + 4.0
    before = w.trial.xyz[: w.sample(t_report)].copy()
    sensed_before = w.sensed.xyz[w.sensed.t < t_report].copy()
    assert w.tool_ready("screwdriver_a", t_report)
    # what happened before the report is unchanged: bit for bit up to the posture filter's look-ahead, within
    # a few cm inside it (trial and sensor)
    exact = w.sample(t_report - POSTURE_LOOKAHEAD)
    np.testing.assert_array_equal(w.trial.xyz[:exact], before[:exact])
    assert np.abs(w.trial.xyz[: before.shape[0]] - before).max() < 0.03
    k_exact = int(np.searchsorted(w.sensed.t, t_report - POSTURE_LOOKAHEAD))
    np.testing.assert_array_equal(w.sensed.xyz[:k_exact], sensed_before[:k_exact])
    tm = w.trial.timings[k]
    assert tm.ready == pytest.approx(t_report) and tm.arrival > t_report
    assert w.waiting_for(t_report - 0.5) == "screwdriver_a" and w.waiting_for(t_report + 0.1) is None
    assert not w.tool_ready("screwdriver_a", t_report + 10.0)  # a second report changes nothing


def test_a_tool_ready_early_costs_no_wait_and_the_task_finishes() -> None:
    w = make()
    for tool in ("screwdriver_a", "screwdriver_b", "scissors"):
        w.tool_ready(tool, 0.0)
    assert not w.trial.waiting.any()
    assert not w.finished(w.trial.duration - 0.1) and w.finished(w.trial.duration)
    assert w.trial.duration < 120.0


def test_bad_arguments() -> None:
    with pytest.raises(ConfigError, match="time_limit"):
        OnlineWorker(TASK, TASK.plans[0], SCENE, SUBJECTS[0], 0, time_limit=float("nan"))
    with pytest.raises(ConfigError, match="unknown object 'hammer'.*screwdriver_a"):
        make().tool_ready("hammer", 1.0)


def test_the_loop_sees_what_a_whole_re_simulation_gives() -> None:
    """Re-simulation is incremental and spread: the joints are simulated only a horizon ahead of the latest
    time asked for and extended as the loop goes on, each report recomputing only from shortly before it. What
    the loop can see (the trial up to now, the frames sensed up to now), its steps and its duration equal, bit
    for bit, a whole simulation with the same reports; the joints past the horizon are not computed."""
    from workmate.sim.online import HORIZON
    from workmate.sim.sensor import sense
    from workmate.sim.worker import simulate_worker

    w = make(seed=5)
    reports = {12.0: "screwdriver_a", 31.0: "screwdriver_b", 47.5: "scissors"}
    for k in range(0, 90 * 30, 3):  # every tenth of a second, as a loop asks
        t = k / 30.0
        w.sample(t)
        for t_r, tool in reports.items():
            if abs(t - t_r) < 0.05:
                w.tool_ready(tool, t)
        if k % 300 == 0 or any(abs(t - t_r) < 0.05 for t_r in reports):
            rng = np.random.default_rng(w.seed)
            full = simulate_worker(TASK, w.plan, SCENE, w.subject, rng, robot_ready=w._robot_ready,
                                   wait_before_reach=True, noise_duration=w._noise_duration)  # fmt: skip
            i = w.sample(t) + 1
            np.testing.assert_array_equal(w.trial.xyz[:i], full.xyz[:i])
            np.testing.assert_array_equal(w.trial.step, full.step)
            assert w.trial.duration == full.duration
            seen = sense(full, w.kinect, np.random.default_rng([*w.seed, 2]), duration=w.time_limit)
            f = int(np.searchsorted(seen.t, t))
            np.testing.assert_array_equal(w.sensed.xyz[:f], seen.xyz[:f])
            ahead = int(round((t + HORIZON + 3.0) * w.trial.rate_hz))  # (asking sample() would extend)
            if t + HORIZON + 3.0 < w.trial.duration:
                assert np.isnan(w.trial.xyz[ahead]).all()  # not computed (yet)

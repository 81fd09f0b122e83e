"""The simulated Table I experiment, model training, the card-task experiment and their commands (smoke size)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from workmate.cli import app
from workmate.errors import ConfigError
from workmate.experiments import card_task as ct
from workmate.experiments import recognition as rc
from workmate.perception.card_task import find_card_task_data, load_card_task
from workmate.perception.files import Recording, save_recording
from workmate.recognition.motion import default_motion_model, load_motion_model
from workmate.scene import load_scene
from workmate.sim import SUBJECTS, KinectConfig
from workmate.task import load_task

runner = CliRunner()


def test_training_subjects_are_new_people_within_the_built_in_ranges() -> None:
    subjects = rc.training_subjects(10, np.random.default_rng(0))
    built_in = {(s.duration_factor, s.upper_arm) for s in SUBJECTS}
    assert all((s.duration_factor, s.upper_arm) not in built_in for s in subjects)
    lo, hi = min(s.upper_arm for s in SUBJECTS), max(s.upper_arm for s in SUBJECTS)
    assert all(lo <= s.upper_arm <= hi for s in subjects)
    assert len({s.name for s in subjects}) == 10


def test_the_shipped_model_is_the_documented_one() -> None:
    model = default_motion_model()
    assert model.motions == load_task("desktop_assembly").motions
    assert model.hidden == 60  # the paper's choice
    assert model.info["seed"] == 0 and "none of S1..S8" in str(model.info["description"])
    assert float(model.info["valid_accuracy"]) > 0.8


def test_recognition_experiment_smoke_and_json() -> None:
    res = rc.run_recognition(rc.RecognitionConfig(subjects=("S3",), trials_per_subject=1))
    doc = res.to_json()
    (s,) = doc["subjects"]
    (t,) = doc["trials"]
    assert t["subject"] == "S3" and t["frames"] > 600  # a trial of ~30 s at 30 Hz, nearly every frame accepted
    for key in ("mc_accuracy", "pr_accuracy", "action_accuracy", "corrected_action_accuracy"):
        assert s[key] == t[key]  # one trial: the subject's mean is that trial's share
        hits = t[key] * t["frames"]
        assert hits == pytest.approx(round(hits), abs=1e-6), key  # a share of the accepted frames
    assert s["mc_accuracy_std"] == 0.0 and s["pr_accuracy_std"] == 0.0
    # the action is right only where its motion is right
    assert t["action_accuracy"] <= t["mc_accuracy"]
    assert s["mc_accuracy"] > 0.7 and s["pr_accuracy"] > 0.7
    assert s["paper_mc_accuracy"] == pytest.approx(0.814)
    assert "pearson_mc_pr" in doc and len(doc["trials"]) == 1
    assert "S3" in rc.format_table(res)


def test_cli_recognition_recognize_and_train(tmp_path: Path) -> None:
    res = runner.invoke(app, ["experiment", "recognition", "--subject", "S1", "--trials", "1", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["subjects"][0]["subject"] == "S1"
    bad = runner.invoke(app, ["experiment", "recognition", "--subject", "S9"])
    assert bad.exit_code == 2 and "S9" in bad.output

    task, scene = load_task("desktop_assembly"), load_scene("desktop_cell")
    sensed = rc.simulate_sensed(task, scene, SUBJECTS[1], 0, (1, 2, 3), KinectConfig())
    rec = Recording(
        t=sensed.t,
        joints=sensed.joints,
        xyz=sensed.xyz,
        valid=sensed.valid,
        motion=tuple(str(m) for m in sensed.motion),
        object=tuple(str(o) for o in sensed.object),
    )
    path = tmp_path / "p1.csv"
    save_recording(rec, path)
    text = runner.invoke(app, ["recognize", str(path)])
    assert text.exit_code == 0, text.output
    assert "frames recognized" in text.stdout and "plan P1" in text.stdout
    js = runner.invoke(app, ["recognize", str(path), "--json", "--paper-reference"])
    doc = json.loads(js.stdout)
    assert len(doc["frames"]) > 0.9 * len(sensed) and doc["frames"][-1]["best_plan"] == "P1"
    assert runner.invoke(app, ["recognize", str(tmp_path / "missing.npz")]).exit_code == 2

    out = tmp_path / "m.npz"
    tr = runner.invoke(app, ["train", "motion", "--out", str(out), "--subjects", "1", "--trials", "1", "--epochs", "1"])
    assert tr.exit_code == 0, tr.output
    assert load_motion_model(out).info["epochs"] == 1
    save_recording(rec, tmp_path / "p1b.npz")
    tr2 = runner.invoke(
        app,
        [
            "train",
            "motion",
            "--force",
            "--out",
            str(out),
            "--epochs",
            "1",
            "--recording",
            str(path),
            "--recording",
            str(tmp_path / "p1b.npz"),
        ],
    )
    assert tr2.exit_code == 0, tr2.output
    assert set(load_motion_model(out).motions) == set(task.motions)


@pytest.mark.skipif(find_card_task_data() is None, reason="card-task recordings (shared/data/card_task) not present")
def test_card_task_experiment_smoke() -> None:
    r = ct.run_card_task(ct.CardTaskConfig(epochs=2, chains_per_plan=1))
    doc = r.to_json()
    assert doc["observed"] == [0.3, 0.5, 1.0]
    n_test = 121  # actor B's clips
    assert len(doc["accuracy"]) == 3
    for a in doc["accuracy"]:
        assert a * n_test == pytest.approx(round(a * n_test), abs=1e-9)  # a share of the test clips
    assert doc["chains"] == 6
    assert doc["object_clips"] == 59  # actor B's take clips
    for a in doc["object_accuracy"]:
        assert a * 59 == pytest.approx(round(a * 59), abs=1e-9)
    # accuracy is the support-weighted recall of the per-class table (an independent identity: a table with
    # precision and recall swapped, or counted over another split, breaks it)
    test = load_card_task(None).splits["test"]
    support = np.bincount([c.action_id for c in test], minlength=len(doc["classes"]))
    assert support.sum() == n_test
    for a, table in zip(doc["accuracy"], doc["per_class"], strict=True):
        assert float(np.dot(table["recall"], support)) / n_test == pytest.approx(a, abs=1e-12)
    assert len(doc["per_class"][0]["f05"]) == 12
    # the project's baselines beside the LSTM, on the LSTM's protocol: a share of actor B's clips at each fraction
    from workmate.recognition.baselines import BASELINES

    assert set(doc["baselines"]) == set(BASELINES) == {"nearest_neighbour", "window_logistic"}
    for name in BASELINES:
        assert len(doc["baselines"][name]) == 3
        for a in doc["baselines"][name]:
            assert 0.0 <= a <= 1.0 and a * n_test == pytest.approx(round(a * n_test), abs=1e-9)
    assert doc["lstm_below_baselines"] == r.losses()
    table = ct.format_table(r)
    for name in BASELINES:
        assert name in table and f"{100 * r.baselines[name][0]:.1f}%" in table


@pytest.mark.skipif(find_card_task_data() is None, reason="card-task recordings (shared/data/card_task) not present")
def test_card_task_over_seeds_gives_mean_and_std() -> None:
    r = ct.run_card_task_seeds(ct.CardTaskConfig(seed=3, epochs=1, chains_per_plan=1), 2)
    assert r.seeds == [3, 4] and r.features == "start"
    acc = np.array(r.accuracy)
    assert acc.shape == (2, 3)
    np.testing.assert_allclose(r.accuracy_mean, acc.mean(axis=0))
    np.testing.assert_allclose(r.accuracy_std, acc.std(axis=0))
    assert r.cpu and "CPU:" in ct.format_seeds_table(r)
    for name in ("nearest_neighbour", "window_logistic"):
        b = np.array(r.baselines[name])
        assert b.shape == (2, 3) and ((b >= 0) & (b <= 1)).all()
        np.testing.assert_allclose(r.baselines_mean[name], b.mean(axis=0))
        np.testing.assert_allclose(r.baselines_std[name], b.std(axis=0))
        assert name in ct.format_seeds_table(r)
    with pytest.raises(ConfigError, match="seeds"):
        ct.run_card_task_seeds(ct.CardTaskConfig(), 0)


def _card_result(lstm: list[float], baselines: dict[str, list[float]]) -> ct.CardTaskResult:
    n = len(load_task("card_task").actions)
    table = {"precision": [1.0] * n, "recall": [1.0] * n, "f05": [1.0] * n}
    return ct.CardTaskResult(
        observed=[0.3, 0.5, 1.0], accuracy=lstm, nn_reference=list(ct.NN_REFERENCE), baselines=baselines,
        per_class=[table] * 3, classes=list(load_task("card_task").actions), object_accuracy=[0.5] * 3,
        object_clips=59, object_beta=1.0, pr_accuracy=0.5, pr_accuracy_paper_reference=0.2, chains=30, model_info={},
    )  # fmt: skip


def test_card_task_table_says_where_the_lstm_is_below_a_baseline() -> None:
    r = _card_result([0.5, 0.8, 0.9], {"nearest_neighbour": [0.6, 0.8, 0.85], "window_logistic": [0.4, 0.7, 0.95]})
    table = ct.format_table(r)
    below = [line.strip() for line in table.splitlines() if "below" in line]
    assert below == [
        "the LSTM is below nearest_neighbour at 30 % seen (0.500 < 0.600)",
        "the LSTM is below window_logistic at 100 % seen (0.900 < 0.950)",
    ]  # equal (0.8 = 0.8 at 50 %) is not below
    assert r.to_json()["lstm_below_baselines"] == [x.removeprefix("the LSTM is ") for x in below]
    assert "60.0%" in table and "95.0%" in table  # the baselines' figures are printed
    never = _card_result([0.9, 0.9, 0.9], {"nearest_neighbour": [0.6, 0.8, 0.9], "window_logistic": [0.4, 0.7, 0.9]})
    assert "below" not in ct.format_table(never) and never.to_json()["lstm_below_baselines"] == []


def test_card_task_seeds_table_compares_the_lstm_mean_with_each_baseline_mean() -> None:
    base = {"nearest_neighbour": [[0.6, 0.7, 0.8], [0.8, 0.7, 0.8]], "window_logistic": [[0.1, 0.1, 0.1]] * 2}
    r = ct.CardTaskSeedsResult(
        seeds=[0, 1], features="start", observed=[0.3, 0.5, 1.0], accuracy=[[0.5, 0.8, 0.9], [0.7, 0.8, 0.9]],
        accuracy_mean=[0.6, 0.8, 0.9], accuracy_std=[0.1, 0.0, 0.0], nn_reference=list(ct.NN_REFERENCE),
        baselines=base, baselines_mean={k: np.mean(v, axis=0).tolist() for k, v in base.items()},
        baselines_std={k: np.std(v, axis=0).tolist() for k, v in base.items()}, pr_accuracy=[0.5, 0.5],
        best_epoch=["3", "4"], valid_accuracy=[0.99, 0.98], cpu="test CPU",
    )  # fmt: skip
    below = [line.strip() for line in ct.format_seeds_table(r).splitlines() if "below" in line]
    assert below == ["the LSTM (mean) is below nearest_neighbour at 30 % seen (0.600 < 0.700)"]
    assert r.to_json()["lstm_below_baselines"] == ["below nearest_neighbour at 30 % seen (0.600 < 0.700)"]
    assert "70.0 ±" in ct.format_seeds_table(r)  # the baseline's mean is printed


def test_card_task_features_are_displacements_by_default() -> None:
    assert ct.CardTaskConfig().features == "start"
    assert ct.card_features("start").names[0] == "start:wrist_right.x"
    assert ct.card_features("wrist").names[0] == "wrist_right.x"


def test_warped_clip_changes_pace_and_reach_about_the_start() -> None:
    from workmate.perception.card_task import CardClip

    xyz = np.stack([np.linspace(0.0, 1.0, 11), np.zeros(11), np.full(11, 0.5)], axis=1)
    clip = CardClip("c", 3, "take card", "taking", "card", xyz)
    fast = ct.warped_clip(clip, 2.0, 1.5)
    assert len(fast) == 6 and fast.action_id == 3
    np.testing.assert_allclose(fast.xyz[0], xyz[0])
    np.testing.assert_allclose(fast.xyz[:, 0], np.linspace(0.0, 1.5, 6))
    assert len(ct.warped_clip(clip, 0.5, 1.0)) == 21


def test_card_task_command_skips_clearly_when_the_data_is_absent(tmp_path: Path) -> None:
    res = runner.invoke(app, ["experiment", "card-task", "--data", str(tmp_path / "none.npz")])
    assert res.exit_code == 0
    assert "skipped: the card-task recordings are not available" in res.output

"""The trajectory-prediction experiment and its commands, at smoke size."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from workmate.cli import app
from workmate.experiments import prediction as pr
from workmate.prediction import NetworkPredictor, RLSConfig, load_trajectory_model
from workmate.prediction.modelfile import default_trajectory_model
from workmate.sim.trials import training_subjects

runner = CliRunner()


def test_the_shipped_trajectory_model_is_the_documented_one() -> None:
    model = default_trajectory_model()
    assert model.hidden == (40, 40, 40)  # the paper's choice: 3 layers of 40 units
    assert model.spec.rate == 10.0 and model.spec.history == 10 and model.spec.horizon == 10  # 1 s -> 1 s
    assert model.info["seed"] == 0 and "none of S1..S8" in str(model.info["description"])


def test_rls_choice_and_evaluation_on_a_small_set() -> None:
    cfg = pr.PredictionConfig(eval_trials_per_subject=1)
    model = default_trajectory_model()
    episodes = pr._episodes(cfg, training_subjects(2, np.random.default_rng(5), "X"), 1, 9)
    rls = pr.choose_rls(model, episodes[:1], stride=3)
    assert (rls.lam, rls.F0) in pr.RLS_GRID
    res = pr.evaluate(model, episodes[:1], [episodes[1:]], rls, stride=3)
    assert set(res.predictors) == set(pr.PREDICTORS)
    for p in res.predictors.values():
        assert 0 < p.ade_05s <= p.ade_1s + 1e-9  # errors grow with the horizon
        assert 0 <= p.coverage <= 1 and p.predictions > 0
    assert res.predictors["network"].ade_1s < res.predictors["constant_velocity"].ade_1s
    assert res.adaptation_gain == pytest.approx(
        1 - res.predictors["network_rls"].ade_1s / res.predictors["network"].ade_1s
    )
    assert all(np.all(np.diff(r) >= 0) for r in res.radius.values())  # the radius grows with the horizon


def test_cli_prediction_json_and_report(tmp_path: Path) -> None:
    res = runner.invoke(
        app, ["experiment", "prediction", "--trials", "1", "--no-card-task", "--json", "--out", str(tmp_path)]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    sim = doc["simulated"]
    for name in pr.PREDICTORS:
        assert {"ade_1s", "fde_1s"} <= set(sim["predictors"][name])
    assert "adaptation_gain" in sim
    assert "skipped" in doc["card_task"]
    assert (tmp_path / "prediction.png").stat().st_size > 10_000
    saved = json.loads((tmp_path / "prediction.json").read_text())
    assert saved["results"] == doc


def test_cli_train_trajectory_smoke(tmp_path: Path) -> None:
    out = tmp_path / "t.npz"
    res = runner.invoke(
        app, ["train", "trajectory", "--out", str(out), "--subjects", "1", "--trials", "1", "--epochs", "1"]
    )
    assert res.exit_code == 0, res.output
    model = load_trajectory_model(out)
    assert model.info["epochs"] == 1
    NetworkPredictor(model, RLSConfig(F0=0.01))  # loads into a predictor


def test_cli_train_trajectory_from_recordings(tmp_path: Path) -> None:
    from workmate.perception.files import Recording, save_recording
    from workmate.scene import load_scene
    from workmate.sim import SUBJECTS, KinectConfig
    from workmate.sim.trials import simulate_sensed
    from workmate.task import load_task

    task, scene = load_task("desktop_assembly"), load_scene("desktop_cell")
    paths = []
    for i in range(2):
        s = simulate_sensed(task, scene, SUBJECTS[i], i, (4, i), KinectConfig())
        rec = Recording(t=s.t, joints=s.joints, xyz=s.xyz, valid=s.valid, motion=tuple(str(m) for m in s.motion))
        paths.append(tmp_path / f"r{i}.npz")
        save_recording(rec, paths[-1])
    out = tmp_path / "t.npz"
    args = ["train", "trajectory", "--out", str(out), "--epochs", "1"]
    res = runner.invoke(app, args + [a for p in paths for a in ("--recording", str(p))])
    assert res.exit_code == 0, res.output
    model = load_trajectory_model(out)
    assert set(model.spec.motions) == set(task.motions) and model.spec.objects == ()

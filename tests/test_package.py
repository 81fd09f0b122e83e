"""The package's public face: ``__version__`` and what each subpackage's ``__init__`` re-exports."""

from __future__ import annotations

import importlib
import importlib.metadata
import types
from pathlib import Path

import pytest

import workmate

ROOT = Path(__file__).resolve().parents[1]
SUBPACKAGES = ("task", "perception", "recognition", "prediction", "planning", "control", "sim", "scene")


def _pyproject_version() -> str:
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    with (ROOT / "pyproject.toml").open("rb") as f:
        return str(tomllib.load(f)["project"]["version"])


def test_version_is_pyprojects() -> None:
    assert workmate.__version__ == _pyproject_version()
    assert workmate.__version__ == importlib.metadata.version("workmate")


def test_version_falls_back_when_not_installed(monkeypatch: pytest.MonkeyPatch) -> None:
    def not_installed(name: str) -> str:
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", not_installed)
    try:
        reloaded = importlib.reload(workmate)
        assert reloaded.__version__ == "0+unknown"
    finally:
        monkeypatch.undo()
        importlib.reload(workmate)
    assert workmate.__version__ == _pyproject_version()


def _package(name: str) -> types.ModuleType:
    return importlib.import_module(name)


@pytest.mark.parametrize("name", ["workmate", *(f"workmate.{s}" for s in SUBPACKAGES)])
def test_every_name_in_all_imports(name: str) -> None:
    pkg = _package(name)
    names = getattr(pkg, "__all__", None)
    assert isinstance(names, list) and names, f"{name} has no explicit __all__"
    assert len(set(names)) == len(names), f"{name}.__all__ lists a name twice"
    missing = [n for n in names if not hasattr(pkg, n)]
    assert missing == [], f"{name}.__all__ names what it does not define: {missing}"
    star: dict[str, object] = {}
    exec(f"from {name} import *", star)  # noqa: S102 - the star import users would write
    assert set(names) <= set(star)


@pytest.mark.parametrize("name", SUBPACKAGES)
def test_public_names_of_each_module_are_re_exported(name: str) -> None:
    """The classes users build (models, configs, results) come from the subpackage itself."""
    expected = {
        "task": {"Task", "Plan", "PlanLibrary", "Reference", "load_task", "task_from_dict"},
        "perception": {"PoseFrame", "FrameError", "Recording", "load_recording", "StreamCleaner", "FeatureExtractor"},
        "recognition": {
            "Recognizer",
            "RecognizerConfig",
            "RecognitionStep",
            "PlanInference",
            "PlanInferenceConfig",
            "PlanEstimate",
            "ObjectFilter",
            "MotionClassifier",
            "MotionModelError",
            "default_motion_model",
            "open_end_dtw",
            "IncrementalOpenEndDTW",
            "bayes_update",
        },
        "prediction": {"NetworkPredictor", "RLSAdapter", "rls_step", "TrajectoryModelError", "load_trajectory_model"},
        "planning": {"Planner", "PlannerConfig", "Decision", "Belief"},
        "control": {"RobotModel", "SafetyController", "EfficiencyController", "capsule_distance"},
        "sim": {"simulate_worker", "sense", "KinectConfig", "SUBJECTS", "simulate_sensed", "calibrated_radius"},
        "scene": {"Scene", "load_scene", "SceneFileError"},
    }[name]
    pkg = _package(f"workmate.{name}")
    assert expected <= set(pkg.__all__), sorted(expected - set(pkg.__all__))


def test_re_exports_are_the_defining_objects() -> None:
    """A re-export is the same object as the module's, not a copy or a second definition."""
    from workmate.recognition import recognizer
    from workmate.scene import model

    assert importlib.import_module("workmate.recognition").Recognizer is recognizer.Recognizer
    assert importlib.import_module("workmate.scene").Scene is model.Scene

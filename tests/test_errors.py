"""One error root: every error class derives from WorkmateError and a builtin; bad input raises the project's errors."""

from __future__ import annotations

import ast
import builtins
import importlib
import pkgutil
from pathlib import Path

import numpy as np
import pytest

import workmate
from workmate.errors import (
    ArrayInputError,
    ConfigError,
    DataNotFoundError,
    FileFormatError,
    ReferencePositionError,
    SceneFileError,
    TaskFileError,
    UnknownActionError,
    WorkmateError,
)
from workmate.perception import FrameError, PoseFrame
from workmate.prediction import PredictionError, RLSAdapter, TrajectoryModelError
from workmate.recognition import (
    IncrementalOpenEndDTW,
    MotionModelError,
    ObjectFilter,
    bayes_update,
    load_motion_model,
    open_end_dtw,
)
from workmate.scene import load_scene
from workmate.sim import KinectConfig
from workmate.task import load_task

SRC = Path(workmate.__file__).parent
DESKTOP = load_task("desktop_assembly")

#: Builtin exception classes beyond the bare roots: what a workmate error must also be.
_ROOTS = (BaseException, Exception)


def _error_classes() -> set[type[BaseException]]:
    """Every exception class defined in a workmate module (all modules imported)."""
    found: set[type[BaseException]] = set()
    for info in pkgutil.walk_packages(workmate.__path__, "workmate."):
        module = importlib.import_module(info.name)
        for value in vars(module).values():
            if isinstance(value, type) and issubclass(value, BaseException) and value.__module__.startswith("workmate"):
                found.add(value)
    return found


def test_every_error_class_derives_from_the_root_and_a_builtin() -> None:
    classes = _error_classes()
    # the walk found the classes of every module, not just errors.py
    known = {
        ArrayInputError,
        ConfigError,
        DataNotFoundError,
        FileFormatError,
        FrameError,
        MotionModelError,
        PredictionError,
        ReferencePositionError,
        SceneFileError,
        TaskFileError,
        TrajectoryModelError,
        UnknownActionError,
        WorkmateError,
    }
    assert known <= classes, sorted(c.__name__ for c in known - classes)
    for cls in classes:
        assert issubclass(cls, WorkmateError), f"{cls.__module__}.{cls.__name__} does not derive from WorkmateError"
        if cls is WorkmateError:
            continue
        builtin = [b for b in cls.__mro__ if b.__module__ == "builtins" and b not in (*_ROOTS, object)]
        assert builtin, f"{cls.__module__}.{cls.__name__} derives from no builtin exception besides Exception"


@pytest.mark.parametrize(
    ("cls", "builtin"),
    [
        (ArrayInputError, ValueError),
        (ConfigError, ValueError),
        (DataNotFoundError, FileNotFoundError),
        (FileFormatError, ValueError),
        (ReferencePositionError, IndexError),
        (SceneFileError, ValueError),
        (TaskFileError, ValueError),
        (UnknownActionError, ValueError),
    ],
)
def test_the_errors_keep_their_builtin_base(cls: type[WorkmateError], builtin: type[Exception]) -> None:
    """Callers that catch the builtin (``except ValueError``) keep working."""
    assert issubclass(cls, builtin) and issubclass(cls, WorkmateError)


def test_the_package_re_exports_the_error_hierarchy() -> None:
    assert workmate.WorkmateError is WorkmateError
    assert workmate.ArrayInputError is ArrayInputError and workmate.ReferencePositionError is ReferencePositionError


#: Files whose bare builtin raises are known and owned by work in progress (issue 11); shrink this set, never grow
#: it: control/robot.py (shape and link checks) and control/safety.py (the step's shape and dt checks).
_PENDING: set[str] = set()
_BUILTIN_EXCEPTIONS = {name for name, v in vars(builtins).items() if isinstance(v, type) and issubclass(v, Exception)}
_INTERNAL = {"AssertionError", "NotImplementedError", "StopIteration", "SystemExit", "KeyboardInterrupt"}


def _bare_raises(path: Path) -> list[str]:
    """``raise X(...)`` / ``raise X`` of a builtin exception class in the file, as ``line: name``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Raise) and node.exc is not None:
            target = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(target, ast.Name) and target.id in _BUILTIN_EXCEPTIONS - _INTERNAL:
                out.append(f"{node.lineno}: {target.id}")
    return out


def test_no_bare_builtin_raise_in_the_library() -> None:
    offenders = {}
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if rel in _PENDING:
            continue
        found = _bare_raises(path)
        if found:
            offenders[rel] = found
    assert offenders == {}, f"raise a WorkmateError subclass instead: {offenders}"


def test_the_scan_sees_a_bare_raise(tmp_path: Path) -> None:
    """The scan above is not vacuous: it finds ``raise ValueError(...)`` and ``raise KeyError``."""
    p = tmp_path / "m.py"
    p.write_text("def f(x):\n    if x:\n        raise ValueError('x')\n    raise KeyError\n", encoding="utf-8")
    assert sorted(_bare_raises(p)) == ["3: ValueError", "4: KeyError"]
    p.write_text("from workmate.errors import ConfigError\nraise ConfigError('x')\n", encoding="utf-8")
    assert _bare_raises(p) == []


# -- representative bad inputs -----------------------------------------------------------------------------


def test_bad_arrays_raise_array_input_error() -> None:
    with pytest.raises(ArrayInputError, match=r"same non-zero length, got shapes \(2,\) and \(3,\)"):
        bayes_update([0.5, 0.5], [1.0, 1.0, 1.0])
    with pytest.raises(ArrayInputError, match=r"\(\.\.\., n >= 1, N >= 1\), got \(3,\)"):
        open_end_dtw(np.zeros(3))
    with pytest.raises(ArrayInputError, match="NaN"):
        IncrementalOpenEndDTW((4,)).step([0.0, np.nan, 0.0, 0.0])
    with pytest.raises(ArrayInputError, match=r"shape must end with the reference length N >= 1, got \(2, 0\)"):
        IncrementalOpenEndDTW((2, 0))
    with pytest.raises(ArrayInputError, match=r"phi must have shape \(3,\) for theta of shape \(3, 2\), got \(2,\)"):
        RLSAdapter(np.zeros((3, 2))).predict(np.zeros(2))
    f = ObjectFilter(DESKTOP)
    n_m = len(DESKTOP.motions)
    with pytest.raises(ArrayInputError, match=rf"shape \({n_m},\), one entry per motion .*fetching.*got shape \(2,\)"):
        f.step(np.ones(2), None, None, {})
    with pytest.raises(ArrayInputError, match=r"wrist must have shape \(3,\)"):
        f.step("taping", [0.0, 0.0], None, {})
    with pytest.raises(FrameError, match=r"xyz must have shape"):
        PoseFrame(t=0.0, joints=("wrist_right",), xyz=np.zeros((2, 3)), valid=np.ones(1, dtype=bool))


def test_bad_positions_names_and_settings_raise_the_project_errors(tmp_path: Path) -> None:
    plan = DESKTOP.plans[0]
    with pytest.raises(ReferencePositionError, match=r"position 9 is outside plan P1; allowed: 0\.\.8"):
        plan.next_human_action(9)
    with pytest.raises(ReferencePositionError, match=r"position -1 is outside plan P1"):
        plan.robot_actions_from(-1)
    with pytest.raises(UnknownActionError, match="allowed actions"):
        DESKTOP.encode("no_such_action")
    with pytest.raises(ConfigError, match="KinectConfig.rate_hz"):
        KinectConfig(rate_hz=0.0)
    with pytest.raises(TaskFileError, match="no such task file"):
        load_task(tmp_path / "absent.yaml")
    with pytest.raises(SceneFileError, match="no such scene file"):
        load_scene(tmp_path / "absent.yaml")
    with pytest.raises(MotionModelError, match="no such file"):
        load_motion_model(tmp_path / "absent.npz")


def test_one_except_clause_catches_them_all(tmp_path: Path) -> None:
    """What the CLI relies on: ``except WorkmateError`` catches every bad input above."""
    bad_calls = [
        lambda: bayes_update([1.0], [1.0, 2.0]),
        lambda: DESKTOP.plans[0].next_human_action(100),
        lambda: load_task(tmp_path / "absent.yaml"),
        lambda: KinectConfig(noise_std=-1.0),
        lambda: open_end_dtw(np.array([[np.nan]])),
    ]
    for call in bad_calls:
        with pytest.raises(WorkmateError):
            call()

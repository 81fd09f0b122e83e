"""The work cell: table, object positions, working area, handover point, robot base, where the person stands.

A scene file is YAML (see ``builtin/desktop_cell.yaml``, the desktop assembly cell of the paper's Section VI.A-B,
for a complete, commented example)::

    name: my_cell
    description: free text
    table: {height: 0.90, x: [-0.6, 0.6], y: [0.0, 0.8]}     # top height and extent of the top (m)
    robot: {model: fanuc_lrmate200id7l, base: [0.0, 0.70, 0.90], reach: 0.911}
    human: {base: [0.0, -0.15, 0.0], facing: [0.0, 1.0]}     # floor point below the pelvis; horizontal facing
    working_area: [0.0, 0.18, 0.90]                          # centre of the working area, on the table top
    handover: [0.30, 0.48, 1.00]                             # where the robot presents a tool
    objects:                                                 # every object the task names
      part: {position: [0.36, 0.06, 0.935], area: parts, place: [-0.04, 0.20, 0.935]}
      screwdriver: {position: [-0.4, 0.62, 0.915], area: tools}
      cables: {position: [-0.16, 0.18, 0.95], area: work}

World frame: x to the person's right, y away from the person across the table, z up; metres. An object's
``position`` is its centre at the start; ``place`` (optional) is where the person puts it down after fetching it
(its mount in the working area; the working-area centre when not given). ``area`` says where it lies:
``parts`` (the part area, the person fetches from it), ``tools`` (the tool area near the robot, which hands the
tools over), ``work`` (the working area: things worked on in place).

Checks (file or Python alike, in :class:`Scene`): objects, places and the working area lie on the table top
(inside its extent, not below its height); the handover point is above the table top; the handover point and
every tool are within the robot's reach (horizontal distance from the base); the person stands outside the
table's extent. Physical bounds, each with its reason next to it: every point lies in the cell
(:data:`CELL_XY`, :data:`CELL_Z`), the table's height is one a person works at (:data:`TABLE_HEIGHT`), the robot
is a model the project knows (:data:`ROBOT_MODELS`) and its reach at most that model's published reach. Types are
strict (a number is a number: ``height: "0.9"`` and ``height: true`` are refused). Every problem raises
:class:`SceneFileError` naming the file, the field, what was given and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from workmate.errors import SceneFileError
from workmate.yamlfile import brief, field_problem, generic_problem, given, name_list, read_yaml, with_more

if TYPE_CHECKING:
    from workmate.task.model import Task

FloatArray = npt.NDArray[np.float64]

#: Scenes shipped with the package (``workmate/scene/builtin/<name>.yaml``).
BUILTIN_SCENES = ("desktop_cell", "large_cell")

#: Allowed values of an object's ``area``.
AREAS = ("parts", "tools", "work")

#: The scene's points and the file fields they come from.
_POINT_FIELDS = {
    "working_area": "working_area",
    "handover": "handover",
    "robot_base": "robot.base",
    "human_base": "human.base",
}

#: Slack (m) for "on the table" checks, so that a position written exactly on an edge passes.
_EPS = 1e-9

#: Robot models the project has a kinematic model of (:mod:`workmate.control.robot`), and each one's published
#: maximum reach (m): FANUC LR Mate 200iD/7L data sheet, 911 mm.
ROBOT_MODELS: dict[str, float] = {"fanuc_lrmate200id7l": 0.911}

#: Where a point of the cell may lie (m, world frame): within 5 m of the origin along x and y (the Kinect V2
#: that watches the cell sees 0.5-4.5 m deep, so nothing it tracks lies farther), ...
CELL_XY = (-5.0, 5.0)
#: ... and from 1 m below the origin (the floor, or a platform the origin is set on) to 3 m above it (above any
#: standing person's reach, about 2.3 m).
CELL_Z = (-1.0, 3.0)

#: Height of the table top (m): what a person works at, seated (desks from about 0.6 m) or standing (workbenches
#: up to about 1.2 m), with slack either way.
TABLE_HEIGHT = (0.4, 1.5)

#: Longest object (or scene) name.
MAX_NAME_CHARS = 100


# -- the scene ---------------------------------------------------------------------------------------------


def _vec(value: Any, n: int, source: str, fld: str) -> FloatArray:
    """A read-only float vector of length n, or a SceneFileError naming the field."""
    try:
        a = np.array(value, dtype=np.float64).reshape(n)
    except (TypeError, ValueError, OverflowError):
        raise SceneFileError(source, fld, f"expected {n} numbers (metres), got {brief(value)}") from None
    a.flags.writeable = False
    return a


def _check_name(scene: Scene, fld: str, name: object) -> None:
    if not isinstance(name, str) or not name.strip():
        raise scene._fail(fld, f"a name is a non-empty string, got {brief(name)}")
    if len(name) > MAX_NAME_CHARS or not name.isprintable():
        raise scene._fail(
            fld, f"a name has at most {MAX_NAME_CHARS} printable characters, got {brief(name, 60)} ({len(name):,})"
        )


@dataclass(frozen=True)
class Table:
    """The table top: its height (m) and its extent ``x = (x_min, x_max)``, ``y = (y_min, y_max)`` (m)."""

    height: float
    x: tuple[float, float]
    y: tuple[float, float]

    def contains_xy(self, p: FloatArray) -> bool:
        """Whether the point's (x, y) lies over the table top (edges included)."""
        return bool(self.x[0] - _EPS <= p[0] <= self.x[1] + _EPS and self.y[0] - _EPS <= p[1] <= self.y[1] + _EPS)


@dataclass(frozen=True, eq=False)
class SceneObject:
    """An object of the cell: its starting centre ``position`` (m), its ``area``, where it is put after fetching."""

    name: str
    position: FloatArray
    area: str
    place: FloatArray | None = None
    description: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vec(self.position, 3, "<python>", f"objects.{self.name}.position"))
        if self.place is not None:
            object.__setattr__(self, "place", _vec(self.place, 3, "<python>", f"objects.{self.name}.place"))


@dataclass(frozen=True, eq=False)
class Scene:
    """A work cell. Load one with :func:`load_scene`; see the module docstring for the fields and checks."""

    name: str
    table: Table
    working_area: FloatArray
    handover: FloatArray
    robot_base: FloatArray
    robot_reach: float
    human_base: FloatArray
    human_facing: FloatArray
    objects: Mapping[str, SceneObject]
    robot_model: str = "fanuc_lrmate200id7l"
    description: str = ""
    source: str = "<python>"
    _positions: dict[str, FloatArray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name, fld in _POINT_FIELDS.items():
            object.__setattr__(self, name, _vec(getattr(self, name), 3, self.source, fld))
        try:
            facing = np.array(self.human_facing, dtype=np.float64).ravel()
        except (TypeError, ValueError):
            facing = np.zeros(0)
        if facing.shape not in ((2,), (3,)):
            raise self._fail("human.facing", f"expected a horizontal direction [x, y], got {brief(self.human_facing)}")
        facing = np.array([facing[0], facing[1], 0.0])
        if not (np.isfinite(facing).all() and np.abs(facing).max() <= 1e3):
            # a direction: only its angle matters; bounded so that its length is computed without overflow
            raise self._fail("human.facing", f"must be finite numbers within [-1000, 1000], got {facing[:2].tolist()}")
        norm = float(np.linalg.norm(facing))
        if not (math.isfinite(norm) and norm > 1e-9):
            raise self._fail(
                "human.facing", f"must be a non-zero horizontal direction [x, y], got {facing[:2].tolist()}"
            )
        object.__setattr__(self, "human_facing", _vec(facing / norm, 3, self.source, "human.facing"))
        object.__setattr__(self, "objects", dict(self.objects))
        self._validate()
        object.__setattr__(self, "_positions", {k: o.position for k, o in self.objects.items()})

    def _fail(self, fld: str, message: str) -> SceneFileError:
        return SceneFileError(self.source, fld, message)

    def _in_cell(self, fld: str, p: FloatArray) -> None:
        (lo, hi), (zlo, zhi) = CELL_XY, CELL_Z
        if not (lo <= p[0] <= hi and lo <= p[1] <= hi and zlo <= p[2] <= zhi):
            raise self._fail(
                fld,
                f"{p.tolist()} is outside the cell; allowed: x and y in [{lo:g}, {hi:g}] m, z in [{zlo:g}, {zhi:g}] m "
                "(what the cell's sensor can see)",
            )

    def _on_table(self, fld: str, p: FloatArray) -> None:
        t = self.table
        if not t.contains_xy(p):
            raise self._fail(
                fld,
                f"(x, y) = ({p[0]:g}, {p[1]:g}) is off the table top; allowed: x in [{t.x[0]:g}, {t.x[1]:g}], "
                f"y in [{t.y[0]:g}, {t.y[1]:g}]",
            )
        if p[2] < t.height - _EPS:
            raise self._fail(fld, f"z = {p[2]:g} is below the table top; allowed: z >= {t.height:g}")

    def _validate(self) -> None:
        t = self.table
        if not self.name:
            raise self._fail("name", "the scene needs a non-empty name")
        _check_name(self, "name", self.name)
        if not isinstance(self.robot_model, str) or self.robot_model not in ROBOT_MODELS:
            raise self._fail(
                "robot.model", f"unknown robot model {brief(self.robot_model)}; allowed: {name_list(ROBOT_MODELS)}"
            )
        for what, value in (("table.height", t.height), ("robot.reach", self.robot_reach)):
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
                raise self._fail(what, f"must be a number of metres, got {brief(value)}")
        if not (math.isfinite(t.height) and t.height > 0):
            raise self._fail("table.height", f"must be a positive height in metres, got {t.height}")
        if not TABLE_HEIGHT[0] <= t.height <= TABLE_HEIGHT[1]:
            raise self._fail(
                "table.height",
                f"{t.height:g} m is no table a person works at; allowed: {TABLE_HEIGHT[0]:g} to {TABLE_HEIGHT[1]:g} m",
            )
        for axis, (lo, hi) in (("x", t.x), ("y", t.y)):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise self._fail(f"table.{axis}", f"must be [min, max] with min < max, got [{lo}, {hi}]")
            if not (CELL_XY[0] <= lo and hi <= CELL_XY[1]):
                raise self._fail(
                    f"table.{axis}",
                    f"[{lo:g}, {hi:g}] reaches outside the cell; allowed: within [{CELL_XY[0]:g}, {CELL_XY[1]:g}] m",
                )
        for name, fld in _POINT_FIELDS.items():
            if not np.isfinite(getattr(self, name)).all():
                raise self._fail(fld, f"must be three finite numbers, got {getattr(self, name).tolist()}")
            self._in_cell(fld, getattr(self, name))
        if not (math.isfinite(self.robot_reach) and self.robot_reach > 0):
            raise self._fail("robot.reach", f"must be a positive distance in metres, got {self.robot_reach}")
        published = ROBOT_MODELS[self.robot_model]
        if self.robot_reach > published + _EPS:
            raise self._fail(
                "robot.reach",
                f"{self.robot_reach:g} m is beyond the published reach of {self.robot_model} ({published:g} m); "
                f"allowed: up to {published:g} m",
            )
        self._on_table("working_area", self.working_area)
        if not t.contains_xy(self.handover) or self.handover[2] <= t.height:
            raise self._fail(
                "handover",
                f"{self.handover.tolist()} must be above the table top: x in [{t.x[0]:g}, {t.x[1]:g}], "
                f"y in [{t.y[0]:g}, {t.y[1]:g}], z > {t.height:g}",
            )
        hx, hy = float(self.human_base[0]), float(self.human_base[1])
        if t.x[0] < hx < t.x[1] and t.y[0] < hy < t.y[1]:
            raise self._fail(
                "human.base",
                f"{self.human_base.tolist()} is under the table; the person stands outside its extent "
                f"(x in [{t.x[0]:g}, {t.x[1]:g}], y in [{t.y[0]:g}, {t.y[1]:g}])",
            )
        self._within_reach("handover", self.handover)
        if not self.objects:
            raise self._fail("objects", "the scene places no objects; give at least one")
        for key, o in self.objects.items():
            _check_name(self, "objects", key)
            if key != o.name:
                raise self._fail(f"objects.{key}", f"key {key!r} differs from the object's name {brief(o.name)}")
            if not isinstance(o.area, str) or o.area not in AREAS:
                raise self._fail(f"objects.{key}.area", f"unknown area {brief(o.area)}; allowed: {', '.join(AREAS)}")
            if not np.isfinite(o.position).all():
                raise self._fail(f"objects.{key}.position", f"must be finite, got {o.position.tolist()}")
            self._in_cell(f"objects.{key}.position", o.position)
            self._on_table(f"objects.{key}.position", o.position)
            if o.place is not None:
                if not np.isfinite(o.place).all():
                    raise self._fail(f"objects.{key}.place", f"must be finite, got {o.place.tolist()}")
                self._in_cell(f"objects.{key}.place", o.place)
                self._on_table(f"objects.{key}.place", o.place)
            if o.area == "tools":
                self._within_reach(f"objects.{key}.position", o.position)

    def _within_reach(self, fld: str, p: FloatArray) -> None:
        d = float(np.hypot(p[0] - self.robot_base[0], p[1] - self.robot_base[1]))
        if d > self.robot_reach:
            raise self._fail(
                fld,
                f"{p.tolist()} is {d:.3f} m (horizontally) from the robot base, beyond its reach of "
                f"{self.robot_reach:g} m; the robot must reach the handover point and every tool",
            )

    # -- lookups -----------------------------------------------------------------------------------------
    @property
    def object_positions(self) -> dict[str, FloatArray]:
        """Starting centre of every object, name -> (3,) array (m, world frame); a fresh, writable copy."""
        return {k: v.copy() for k, v in self._positions.items()}

    @property
    def human_right(self) -> FloatArray:
        """Unit horizontal vector to the person's right (the facing turned by -90 degrees about z)."""
        f = self.human_facing
        return np.array([f[1], -f[0], 0.0])

    def placement(self, name: str) -> FloatArray:
        """Where the person puts ``name`` down after fetching it: its ``place``, else the working-area centre."""
        o = self.objects.get(name)
        if o is None:
            raise self._fail(
                "objects", f"the scene has no object {brief(name)}; it has: {name_list(self.objects, sort=False)}"
            )
        return (o.place if o.place is not None else self.working_area).copy()

    def missing_objects(self, task: Task) -> tuple[str, ...]:
        """The task's objects this scene does not place, in task order."""
        return tuple(o for o in task.objects if o not in self.objects)

    def check_task(self, task: Task) -> None:
        """Raise :class:`SceneFileError` naming every object of ``task`` that the scene does not place."""
        missing = self.missing_objects(task)
        if missing:
            raise self._fail(
                "objects",
                f"scene {self.name!r} has no position for {name_list(missing, sort=False)} of task {task.name!r}; "
                f"it places: {name_list(self.objects, sort=False)}",
            )


# -- the file format ---------------------------------------------------------------------------------------

_Num = Annotated[float, Field(strict=True, allow_inf_nan=False)]
_Vec3 = tuple[_Num, _Num, _Num]
_Str = Annotated[str, Field(strict=True)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _TableSpec(_Strict):
    height: _Num
    x: tuple[_Num, _Num]
    y: tuple[_Num, _Num]


class _RobotSpec(_Strict):
    model: _Str = "fanuc_lrmate200id7l"
    base: _Vec3
    reach: _Num


class _HumanSpec(_Strict):
    base: _Vec3
    facing: tuple[_Num, _Num] = (0.0, 1.0)


class _ObjectSpec(_Strict):
    position: _Vec3
    area: Literal["parts", "tools", "work"]
    place: _Vec3 | None = None
    description: _Str = ""


class _SceneSpec(_Strict):
    name: _Str
    description: _Str = ""
    table: _TableSpec
    robot: _RobotSpec
    human: _HumanSpec
    working_area: _Vec3
    handover: _Vec3
    objects: dict[_Str, _ObjectSpec]


def _model_at(loc: tuple[int | str, ...]) -> type[BaseModel]:
    """The schema model that holds the field at ``loc`` (for listing its allowed fields)."""
    if len(loc) <= 1:
        return _SceneSpec
    if loc[0] == "objects":
        return _ObjectSpec if len(loc) > 2 else _SceneSpec
    models: dict[str, type[BaseModel]] = {"table": _TableSpec, "robot": _RobotSpec, "human": _HumanSpec}
    return models.get(str(loc[0]), _SceneSpec)


#: Fields that hold a vector, and its length.
_VECTORS = {"x": 2, "y": 2, "facing": 2, "base": 3, "position": 3, "place": 3, "working_area": 3, "handover": 3}


def _validation_error(source: str, exc: ValidationError) -> SceneFileError:
    """One clear message from pydantic's errors: unknown fields (likely typos) first, with the allowed fields."""
    errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
    err = errors[0]
    loc = tuple(err["loc"])
    is_key = bool(loc) and loc[-1] == "[key]"
    if is_key:
        loc = loc[:-1]
    element: int | None = None
    if len(loc) >= 2 and isinstance(loc[-1], int) and str(loc[-2]) in _VECTORS:  # one number of a vector
        element, loc = loc[-1], loc[:-1]
    where = ".".join(brief(p, 60).strip("'") if not isinstance(p, int) else str(p) for p in loc) or "(top level)"
    last = str(loc[-1]) if loc else ""
    vector = f"expected a list of {_VECTORS.get(last, 3)} numbers (metres)"
    common = field_problem(err, loc, is_key, _model_at) if element is None or is_key else None
    if common is not None:
        message = common
    elif err["type"] == "missing" or (last in _VECTORS and err["type"] in ("too_short", "too_long", "tuple_type")):
        message = f"{vector}, got {'fewer' if err['type'] == 'missing' else brief(err.get('input'))}"
    elif element is not None:
        message = f"{vector}; element {element} is not a finite number (given: {given(err.get('input'))})"
    elif err["type"] == "literal_error":
        message = f"unknown value {brief(err.get('input'))}; allowed: {', '.join(AREAS)}"
    elif err["type"] in ("float_type", "finite_number", "float_parsing"):
        message = f"expected a finite number (metres), got {given(err.get('input'))}"
    else:
        message = generic_problem(err)
    return SceneFileError(source, where, with_more(message, len(errors)))


def scene_from_dict(data: object, source: str = "<dict>") -> Scene:
    """Validate a parsed scene document and build the :class:`Scene`."""
    if not isinstance(data, dict):
        raise SceneFileError(source, "(top level)", f"expected a mapping of scene fields, got {type(data).__name__}")
    try:
        spec = _SceneSpec.model_validate(data)
    except ValidationError as exc:
        raise _validation_error(source, exc) from None
    objects = {
        k: SceneObject(k, np.array(o.position), o.area, None if o.place is None else np.array(o.place), o.description)
        for k, o in spec.objects.items()
    }
    return Scene(
        name=spec.name,
        description=spec.description,
        table=Table(spec.table.height, spec.table.x, spec.table.y),
        working_area=np.array(spec.working_area),
        handover=np.array(spec.handover),
        robot_base=np.array(spec.robot.base),
        robot_reach=spec.robot.reach,
        robot_model=spec.robot.model,
        human_base=np.array(spec.human.base),
        human_facing=np.array(spec.human.facing),
        objects=objects,
        source=source,
    )


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a built-in scene by name (``desktop_cell``) or a scene file by path."""
    data, source = read_yaml(name_or_path, "workmate.scene", BUILTIN_SCENES, "scene", SceneFileError)
    return scene_from_dict(data, source)

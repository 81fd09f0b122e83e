"""Recordings on disk: bring your own skeleton data and replay it.

A :class:`Recording` holds T frames of J named joints: timestamps ``t`` (T,) in seconds, positions ``xyz``
(T, J, 3) in metres in the world frame (see :mod:`workmate.perception.frame`), validity ``valid`` (T, J), and
optional per-frame labels ``motion`` and ``object`` (names from the task file; ``""`` for an unlabelled frame).
:meth:`Recording.frames` yields :class:`PoseFrame` objects for a pose stream. Two formats, chosen by extension:

``.npz`` (read with ``allow_pickle=False``: no object arrays)
    ``t`` (T,) float; ``joints`` (J,) unicode; ``xyz`` (T, J, 3) float; optional ``valid`` (T, J) bool (default:
    where ``xyz`` is finite); optional ``motion``, ``object`` (T,) unicode. For a replay through the whole system
    (``workmate run``), also optional: ``received`` (T,) float, when each frame reached the robot (s, the clock of
    ``t``; default: ``t`` plus the replay's latency); ``body`` (T,) int, the tracker's body id of each frame (a
    tracker that sees several people interleaves their frames; default: all 0); ``object_names`` (O,) unicode with
    ``object_xyz`` (T, O, 3) float, the object positions observed with each frame (m; NaN: not observed). No
    other keys.

``.csv`` (UTF-8, long format: one row per joint per frame)
    header ``t,joint,x,y,z`` plus optional ``motion``, ``object`` columns (any order). An empty x, y or z, or
    ``nan``, marks a joint the tracker did not see. Consecutive rows with the same ``t`` form one frame (a joint
    named twice starts a new frame with the same ``t``); a joint with no row in a frame is missing there. All
    rows of one frame must carry the same labels. For example::

        t,joint,x,y,z,motion,object
        0.0,wrist_right,0.31,0.42,0.95,taking,card
        0.0,elbow_right,0.25,0.18,1.02,taking,card
        0.0333,wrist_right,0.32,0.43,0.95,taking,card
        0.0333,elbow_right,,,,taking,card

Timestamps are kept exactly as the file has them: out-of-order, duplicate or NaN timestamps are *not* load
errors; replaying through :class:`~workmate.perception.stream.StreamCleaner` drops and counts those frames.
Everything else that is wrong (unknown extension, missing or unknown key or column, wrong shapes, non-numeric
values, inconsistent labels) raises :class:`~workmate.perception.frame.FrameError` naming the file, the key or
line, what is wrong and what is allowed; a file that does not exist raises
:class:`~workmate.errors.DataNotFoundError`.
"""

from __future__ import annotations

import csv
import math
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from workmate.errors import DataNotFoundError
from workmate.perception.frame import BoolArray, FloatArray, FrameError, PoseFrame, finite_rows

FORMATS = (".npz", ".csv")
_NPZ_REQUIRED = ("t", "joints", "xyz")
_NPZ_OPTIONAL = ("valid", "motion", "object", "received", "body", "object_names", "object_xyz")
_SYSTEM_KEYS = ("received", "body", "object_names", "object_xyz")
_CSV_REQUIRED = ("t", "joint", "x", "y", "z")
_CSV_OPTIONAL = ("motion", "object")
_LABELS = ("motion", "object")


@dataclass(frozen=True, eq=False)
class Recording:
    """T frames of J joints: ``t`` (T,) s, ``xyz`` (T, J, 3) m, ``valid`` (T, J), optional per-frame labels."""

    t: FloatArray
    joints: tuple[str, ...]
    xyz: FloatArray
    valid: BoolArray
    motion: tuple[str, ...] | None = None
    object: tuple[str, ...] | None = None
    source: str = "<python>"
    received: FloatArray | None = None
    body: npt.NDArray[np.int64] | None = None
    object_names: tuple[str, ...] | None = None
    object_xyz: FloatArray | None = None

    def __post_init__(self) -> None:
        src = self.source
        try:
            t = np.asarray(self.t, dtype=np.float64)
            xyz = np.asarray(self.xyz, dtype=np.float64)
            valid = np.asarray(self.valid, dtype=bool)
        except (TypeError, ValueError) as e:
            raise FrameError(f"{src}: t, xyz and valid must be numeric arrays: {e}") from None
        if t.ndim != 1 or len(t) == 0:
            raise FrameError(f"{src}: t must have shape (T,) with T >= 1 frames, got shape {t.shape}")
        joints = self.joints
        if isinstance(joints, str) or not joints or not all(isinstance(j, str) and j for j in joints):
            raise FrameError(f"{src}: joints must be a non-empty sequence of non-empty names, got {joints!r}")
        joints = tuple(joints)
        if len(set(joints)) != len(joints):
            dup = sorted({j for j in joints if joints.count(j) > 1})
            raise FrameError(f"{src}: joints: duplicate names {dup}; each joint may appear once")
        n_t, n_j = len(t), len(joints)
        if xyz.shape != (n_t, n_j, 3):
            raise FrameError(f"{src}: xyz must have shape (T, J, 3) = ({n_t}, {n_j}, 3), got {xyz.shape}")
        if valid.shape != (n_t, n_j):
            raise FrameError(f"{src}: valid must have shape (T, J) = ({n_t}, {n_j}), got {valid.shape}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "xyz", xyz)
        object.__setattr__(self, "valid", valid & finite_rows(xyz))
        for name in _LABELS:
            labels = getattr(self, name)
            if labels is None:
                continue
            if isinstance(labels, str) or not all(isinstance(s, str) for s in labels):
                raise FrameError(f"{src}: {name} must be a sequence of strings (one label per frame), got {labels!r}")
            labels = tuple(labels)
            if len(labels) != n_t:
                raise FrameError(f"{src}: {name} must have one label per frame ({n_t}), got {len(labels)}")
            object.__setattr__(self, name, labels)
        self._check_system_fields(n_t)

    def _check_system_fields(self, n_t: int) -> None:
        src = self.source
        if self.received is not None:
            received = np.asarray(self.received, dtype=np.float64)
            if received.shape != (n_t,):
                raise FrameError(f"{src}: received must have shape (T,) = ({n_t},), got {received.shape}")
            object.__setattr__(self, "received", received)
        if self.body is not None:
            body = np.asarray(self.body)
            if body.shape != (n_t,) or body.dtype.kind not in "iu":
                raise FrameError(f"{src}: body must be integer body ids of shape (T,) = ({n_t},), got {body.dtype} "
                                 f"{body.shape}")  # fmt: skip
            object.__setattr__(self, "body", body.astype(np.int64))
        if (self.object_names is None) != (self.object_xyz is None):
            raise FrameError(f"{src}: object_names and object_xyz come together (one given without the other)")
        if self.object_names is not None:
            names = self.object_names
            if isinstance(names, str) or not all(isinstance(n, str) and n for n in names) or not names:
                raise FrameError(f"{src}: object_names must be a non-empty sequence of names, got {names!r}")
            names = tuple(names)
            if len(set(names)) != len(names):
                raise FrameError(f"{src}: object_names: duplicate names; each object may appear once")
            oxyz = np.asarray(self.object_xyz, dtype=np.float64)
            if oxyz.shape != (n_t, len(names), 3):
                raise FrameError(f"{src}: object_xyz must have shape (T, O, 3) = ({n_t}, {len(names)}, 3), got "
                                 f"{oxyz.shape}")  # fmt: skip
            object.__setattr__(self, "object_names", names)
            object.__setattr__(self, "object_xyz", oxyz)

    def objects_at(self, k: int) -> dict[str, FloatArray] | None:
        """The object positions observed with frame ``k`` (m; those not observed left out), or None."""
        if self.object_names is None or self.object_xyz is None:
            return None
        xyz = self.object_xyz[k]
        return {n: xyz[i] for i, n in enumerate(self.object_names) if np.isfinite(xyz[i]).all()}

    def __len__(self) -> int:
        return len(self.t)

    @property
    def rate_hz(self) -> float:
        """Frame rate estimate (Hz): 1 / the median positive time step; NaN with fewer than two ordered frames."""
        dt = np.diff(self.t)
        dt = dt[np.isfinite(dt) & (dt > 0)]
        return float(1.0 / np.median(dt)) if len(dt) else math.nan

    def frames(self) -> Iterator[PoseFrame]:
        """The frames in file order (timestamps as recorded)."""
        for k in range(len(self.t)):
            yield PoseFrame(t=float(self.t[k]), joints=self.joints, xyz=self.xyz[k], valid=self.valid[k])


def load_recording(path: str | Path) -> Recording:
    """Read a ``.npz`` or ``.csv`` recording (format in the module docstring)."""
    path = Path(path)
    ext = _extension(path)
    if not path.is_file():
        raise DataNotFoundError(f"{path}: no such recording file")
    return _load_npz(path) if ext == ".npz" else _load_csv(path)


def save_recording(rec: Recording, path: str | Path) -> None:
    """Write a recording as ``.npz`` or ``.csv`` (by extension); :func:`load_recording` reads it back."""
    path = Path(path)
    if _extension(path) == ".npz":
        arrays: dict[str, Any] = {"t": rec.t, "joints": np.array(rec.joints, dtype=np.str_), "xyz": rec.xyz}
        arrays["valid"] = rec.valid
        for name in _LABELS:
            labels = getattr(rec, name)
            if labels is not None:
                arrays[name] = np.array(labels, dtype=np.str_)
        for name in _SYSTEM_KEYS:
            value = getattr(rec, name)
            if value is not None:
                arrays[name] = np.array(value, dtype=np.str_) if name == "object_names" else value
        with path.open("wb") as f:
            np.savez(f, **arrays)
        return
    given = [name for name in _SYSTEM_KEYS if getattr(rec, name) is not None]
    if given:
        raise FrameError(f"{path}: a .csv recording cannot hold {', '.join(given)}; save it as .npz")
    labels = [name for name in _LABELS if getattr(rec, name) is not None]
    with path.open("w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow([*_CSV_REQUIRED, *labels])
        for k in range(len(rec)):
            extra = [getattr(rec, name)[k] for name in labels]
            for j, joint in enumerate(rec.joints):
                xyz = [repr(float(v)) for v in rec.xyz[k, j]] if rec.valid[k, j] else ["", "", ""]
                w.writerow([repr(float(rec.t[k])), joint, *xyz, *extra])


def _extension(path: Path) -> str:
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise FrameError(f"{path}: unknown recording format {path.suffix!r}; allowed: {', '.join(FORMATS)}")
    return ext


def read_npz(path: Path) -> dict[str, npt.NDArray[Any]]:
    """All arrays of an ``.npz`` archive, read with ``allow_pickle=False``; :class:`FrameError` if it is not one."""
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise FrameError(f"{path}: holds a single array, not an .npz archive of named arrays")
        with z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        if isinstance(e, FrameError):
            raise
        raise FrameError(f"{path}: cannot read as .npz (allowed: numeric and unicode arrays, no pickles): {e}") from e


def _load_npz(path: Path) -> Recording:
    raw = read_npz(path)
    allowed = _NPZ_REQUIRED + _NPZ_OPTIONAL
    missing = [k for k in _NPZ_REQUIRED if k not in raw]
    if missing:
        raise FrameError(f"{path}: missing key(s) {missing}; required: {', '.join(_NPZ_REQUIRED)}")
    unknown = sorted(set(raw) - set(allowed))
    if unknown:
        raise FrameError(f"{path}: unknown key(s) {unknown}; allowed: {', '.join(allowed)}")
    kinds = {"t": "iuf", "xyz": "iuf", "joints": "U", "valid": "b", "motion": "U", "object": "U", "received": "iuf",
             "body": "iu", "object_names": "U", "object_xyz": "iuf"}  # fmt: skip
    what = {"iuf": "numeric", "U": "unicode strings", "b": "bool"}
    for k, arr in raw.items():
        if arr.dtype.kind not in kinds[k]:
            raise FrameError(f"{path}: key {k!r}: dtype {arr.dtype} is not allowed; it must be {what[kinds[k]]}")
    for k in ("joints", "motion", "object", "object_names"):
        if k in raw and raw[k].ndim != 1:
            raise FrameError(f"{path}: key {k!r} must be one-dimensional, got shape {raw[k].shape}")
    xyz = raw["xyz"].astype(np.float64)
    valid = raw["valid"] if "valid" in raw else finite_rows(xyz)
    labels: dict[str, Any] = {k: tuple(str(s) for s in raw[k]) for k in _LABELS if k in raw}
    joints = tuple(str(j) for j in raw["joints"])
    extra: dict[str, Any] = {k: raw[k] for k in ("received", "body", "object_xyz") if k in raw}
    if "object_names" in raw:
        extra["object_names"] = tuple(str(n) for n in raw["object_names"])
    return Recording(t=raw["t"], joints=joints, xyz=xyz, valid=valid, source=str(path), **labels, **extra)


def _load_csv(path: Path) -> Recording:
    frames: list[tuple[float, dict[str, tuple[float, float, float]], dict[str, tuple[str, int]]]] = []
    try:
        with path.open(encoding="utf-8", newline="") as f:
            reader = csv.reader(f)
            header = [h.strip() for h in next(reader, [])]
            cols = _csv_columns(path, header)
            for row in reader:
                if not row or (len(row) == 1 and not row[0].strip()):
                    continue  # blank line
                line = reader.line_num
                if len(row) != len(header):
                    raise FrameError(
                        f"{path}: line {line}: {len(row)} fields, expected {len(header)} ({','.join(header)})"
                    )
                cell = {name: row[i].strip() for name, i in cols.items()}
                t = _number(path, line, "t", cell["t"])
                joint = cell["joint"]
                if not joint:
                    raise FrameError(f"{path}: line {line}: joint is empty; give a joint name")
                xs = [cell[a] for a in ("x", "y", "z")]
                p = tuple(math.nan if not s else _number(path, line, a, s) for a, s in zip("xyz", xs, strict=True))
                cur = frames[-1] if frames else None
                same_t = cur is not None and (cur[0] == t or (math.isnan(cur[0]) and math.isnan(t)))
                if cur is None or not same_t or joint in cur[1]:
                    cur = (t, {}, {name: (cell[name], line) for name in _LABELS if name in cell})
                    frames.append(cur)
                for name, (label, first) in cur[2].items():
                    if cell[name] != label:
                        raise FrameError(
                            f"{path}: line {line}: {name} {cell[name]!r} differs from {label!r} at line {first} "
                            f"for the same frame (t={t}); all rows of one frame must carry the same label"
                        )
                cur[1][joint] = (p[0], p[1], p[2])
    except UnicodeDecodeError as e:
        raise FrameError(f"{path}: not UTF-8 text ({e}); allowed: a UTF-8 CSV file") from None
    except csv.Error as e:
        raise FrameError(f"{path}: malformed CSV: {e}") from None
    if not frames:
        raise FrameError(f"{path}: no data rows after the header; a recording needs at least one frame")
    joints = tuple(dict.fromkeys(j for _, rows, _ in frames for j in rows))
    xyz = np.full((len(frames), len(joints), 3), np.nan)
    for k, (_, rows, _) in enumerate(frames):
        for joint, p in rows.items():
            xyz[k, joints.index(joint)] = p
    labels: dict[str, Any] = {name: tuple(fr[2][name][0] for fr in frames) for name in _LABELS if name in cols}
    t_all = np.array([fr[0] for fr in frames])
    return Recording(t=t_all, joints=joints, xyz=xyz, valid=finite_rows(xyz), source=str(path), **labels)


def _csv_columns(path: Path, header: list[str]) -> dict[str, int]:
    allowed = _CSV_REQUIRED + _CSV_OPTIONAL
    if not header:
        raise FrameError(f"{path}: empty file; the first line must be a header like {','.join(_CSV_REQUIRED)}")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise FrameError(f"{path}: line 1: duplicate column(s) {dup}; name each column once")
    missing = [c for c in _CSV_REQUIRED if c not in header]
    if missing:
        raise FrameError(f"{path}: line 1: missing column(s) {missing}; required: {','.join(_CSV_REQUIRED)}")
    unknown = [h for h in header if h not in allowed]
    if unknown:
        raise FrameError(f"{path}: line 1: unknown column(s) {unknown}; allowed: {','.join(allowed)}")
    return {h: i for i, h in enumerate(header)}


def _number(path: Path, line: int, column: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise FrameError(f"{path}: line {line}: {column} {text!r} is not a number") from None

"""Weights-only model files: an ``.npz`` of float64 arrays plus one JSON string of metadata, never a pickle.

Every model file is untrusted input: :func:`load_weights` checks the zip signature, loads with
``allow_pickle=False``, validates the metadata's format and version and that the archive holds exactly the
expected keys, all float64; each failure raises the caller's error naming the file and what is wrong.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from workmate.errors import ConfigError

METADATA_KEY = "metadata"
#: What reading an untrusted archive may raise. MemoryError: an array header may declare any shape (a forged one,
#: terabytes), and numpy allocates the array before it finds the data missing.
_READ_ERRORS = (OSError, ValueError, EOFError, KeyError, MemoryError, zipfile.BadZipFile)


def frozen_float64(key: str, value: Any, error: Callable[[str], Exception]) -> np.ndarray[Any, Any]:
    """``value`` as a read-only float64 array (a model's weights); ``error`` if it is not convertible."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise error(f"{key}: not convertible to a float64 array ({exc})") from exc
    a.setflags(write=False)
    return a


def save_weights(path: str | Path, arrays: Mapping[str, Any], metadata: Mapping[str, Any]) -> None:
    """Write ``arrays`` (as float64) and ``metadata`` (as a JSON string) to exactly ``path``.

    Raises :class:`~workmate.errors.ConfigError` for metadata JSON cannot hold (NaN, infinity, other objects)
    before anything is written.
    """
    out: dict[str, Any] = {key: np.asarray(a, dtype=np.float64) for key, a in arrays.items()}
    try:
        text = json.dumps(dict(metadata), allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"{path}: metadata not representable as JSON ({exc}); allowed: str, int, finite float, bool, None, "
            "and lists and str-keyed dicts of them"
        ) from None
    out[METADATA_KEY] = np.array(text)
    with Path(path).open("wb") as f:
        np.savez(f, **out)


def load_weights(
    path: str | Path,
    *,
    kind: str,
    file_format: str,
    version: int,
    expected_keys: Callable[[dict[str, Any]], set[str]],
    error: Callable[[str], Exception],
) -> tuple[dict[str, np.ndarray[Any, Any]], dict[str, Any]]:
    """The arrays and the metadata of a file written by :func:`save_weights`.

    ``expected_keys(metadata)`` gives the array keys the file must hold (it may raise ``error`` for bad
    metadata); ``error(message)`` builds the exception to raise (its message should start with the path).
    """
    p = Path(path)
    if not p.is_file():
        raise error("no such file")
    try:
        with p.open("rb") as f:
            signature = f.read(4)
    except OSError as exc:
        raise error(f"cannot be read ({exc})") from exc
    if signature != b"PK\x03\x04":
        raise error(f"not an .npz archive (starts with {signature!r}, not the zip signature b'PK\\x03\\x04')")
    try:
        archive = np.load(p, allow_pickle=False)
    except _READ_ERRORS as exc:
        raise error(f"corrupt .npz archive ({type(exc).__name__}: {exc})") from exc
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise error(f"not an .npz archive (it holds a single {type(archive).__name__})")
    with archive:
        keys = set(archive.files)
        if METADATA_KEY not in keys:
            raise error(f"missing key(s) [{METADATA_KEY!r}]; a {kind} file has a {METADATA_KEY!r} key")
        metadata = _metadata(_read(archive, METADATA_KEY, error), kind, file_format, version, error)
        expected = expected_keys(metadata) | {METADATA_KEY}
        if expected - keys:
            raise error(f"missing key(s) {sorted(expected - keys)}; a {kind} has {sorted(expected)}")
        if keys - expected:
            raise error(f"unexpected key(s) {sorted(keys - expected)}; a {kind} has {sorted(expected)}")
        arrays = {key: _read(archive, key, error) for key in sorted(expected - {METADATA_KEY})}
    for key, arr in arrays.items():
        if arr.dtype != np.float64:
            raise error(f"key {key!r}: dtype {arr.dtype} given, float64 expected")
    return arrays, metadata


def _read(archive: Any, key: str, error: Callable[[str], Exception]) -> np.ndarray[Any, Any]:
    try:
        return np.asarray(archive[key])
    except _READ_ERRORS as exc:
        raise error(f"key {key!r}: corrupt, or not readable without pickle ({type(exc).__name__}: {exc})") from exc


def _metadata(
    arr: np.ndarray[Any, Any], kind: str, file_format: str, version: int, error: Callable[[str], Exception]
) -> dict[str, Any]:
    if arr.dtype.kind != "U" or arr.shape != ():
        raise error(f"key {METADATA_KEY!r}: dtype {arr.dtype}, shape {arr.shape} given, a JSON str expected")
    try:
        meta = json.loads(str(arr[()]))
    except ValueError as exc:
        raise error(f"key {METADATA_KEY!r}: not valid JSON ({exc})") from exc
    except RecursionError:
        raise error(f"key {METADATA_KEY!r}: JSON nested too deeply to read; metadata is a few levels deep") from None
    if not isinstance(meta, dict):
        raise error(f"key {METADATA_KEY!r}: a JSON {type(meta).__name__} given, an object expected")
    if meta.get("format") != file_format or meta.get("version") != version:
        raise error(
            f"metadata: format {meta.get('format')!r} version {meta.get('version')!r} given, "
            f"{file_format!r} version {version} expected (a {kind})"
        )
    return meta

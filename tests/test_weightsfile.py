"""Weights-only model files (workmate.weightsfile): the round trip and every rejection of an untrusted file.

The model loaders built on it (motion model, trajectory model) have their own file tests in test_motion.py and
test_prediction.py; these test the module's contract directly, with an error class of the caller's choosing.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from workmate.errors import ConfigError, WorkmateError
from workmate.weightsfile import METADATA_KEY, frozen_float64, load_weights, save_weights

FORMAT, VERSION, KIND = "workmate.test_model", 3, "test model"
KEYS = {"W", "b"}


class WeightsError(WorkmateError, ValueError):
    """The caller's error (a model loader passes its own, e.g. MotionModelError)."""


def _load(path: Path, keys: Callable[[dict[str, Any]], set[str]] = lambda _m: KEYS) -> tuple[dict[str, Any], dict]:
    return load_weights(
        path,
        kind=KIND,
        file_format=FORMAT,
        version=VERSION,
        expected_keys=keys,
        error=lambda message: WeightsError(f"{path}: {message}"),
    )


def _meta(**change: Any) -> dict[str, Any]:
    return {"format": FORMAT, "version": VERSION, "info": {"seed": 0, "note": "é"}, **change}


def _arrays() -> dict[str, Any]:
    return {"W": np.arange(6.0).reshape(2, 3), "b": np.array([0.5, -1.5])}


def _write_raw(path: Path, arrays: dict[str, Any], allow_pickle: bool = False) -> Path:
    """An .npz written by numpy directly (what a hand-made or hostile file may hold)."""
    with path.open("wb") as f:
        np.savez(f, allow_pickle=allow_pickle, **arrays)
    return path


def _with_metadata(path: Path, metadata: Any, **arrays: Any) -> Path:
    return _write_raw(path, {**_arrays(), METADATA_KEY: metadata, **arrays})


# -- the round trip ---------------------------------------------------------------------------------------------


def test_round_trip_keeps_values_bits_and_metadata(tmp_path: Path) -> None:
    path = tmp_path / "model"  # no suffix: written under exactly this name
    arrays = {"W": [[1, 2, 3], [4, 5, 6]], "b": np.array([0.1, math.pi], dtype=np.float64)}
    meta = _meta(nested={"a": [1, 2.5, None, True]})
    save_weights(path, arrays, meta)
    assert path.is_file() and not (tmp_path / "model.npz").exists()
    got, got_meta = _load(path)
    assert set(got) == KEYS
    assert got["W"].dtype == np.float64 and got["W"].tolist() == [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    assert got["b"].tobytes() == arrays["b"].tobytes()  # bit for bit
    assert got_meta == meta
    # on disk: the arrays, one JSON string, nothing pickled
    with np.load(path, allow_pickle=False) as archive:
        assert sorted(archive.files) == ["W", "b", METADATA_KEY]
        assert json.loads(str(archive[METADATA_KEY][()])) == meta


def test_expected_keys_may_depend_on_the_metadata(tmp_path: Path) -> None:
    path = tmp_path / "m.npz"
    save_weights(path, {f"W{i}": np.zeros(i + 1) for i in range(3)}, _meta(layers=3))
    got, meta = _load(path, lambda m: {f"W{i}" for i in range(m["layers"])})
    assert sorted(got) == ["W0", "W1", "W2"] and [a.shape for _, a in sorted(got.items())] == [(1,), (2,), (3,)]


def test_expected_keys_may_reject_the_metadata(tmp_path: Path) -> None:
    path = tmp_path / "m.npz"
    save_weights(path, _arrays(), _meta())

    def keys(meta: dict[str, Any]) -> set[str]:
        raise WeightsError(f"{path}: metadata: no 'layers'")

    with pytest.raises(WeightsError, match="no 'layers'"):
        _load(path, keys)


def test_save_rejects_metadata_json_cannot_hold(tmp_path: Path) -> None:
    path = tmp_path / "m.npz"
    for bad in (math.nan, math.inf, object(), {1, 2}):
        with pytest.raises(ConfigError, match="metadata not representable as JSON"):
            save_weights(path, _arrays(), _meta(x=bad))
    assert not path.exists()  # nothing written


def test_frozen_float64_is_read_only_and_reports_bad_values() -> None:
    a = frozen_float64("W", [[1, 2], [3, 4]], WeightsError)
    assert a.dtype == np.float64 and not a.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        a[0, 0] = 9.0
    src = np.ones(2)
    b = frozen_float64("b", src, WeightsError)
    src[0] = 5.0
    assert b[0] == 1.0  # a copy, not a view of the caller's array
    with pytest.raises(WeightsError, match=r"W: not convertible to a float64 array"):
        frozen_float64("W", [[1, 2], [3]], WeightsError)
    with pytest.raises(WeightsError, match=r"b: not convertible"):
        frozen_float64("b", ["x"], WeightsError)


# -- every rejection ------------------------------------------------------------------------------------------


def _npy(path: Path) -> Path:
    with path.open("wb") as f:
        np.save(f, np.zeros(3))
    return path


def _truncated(path: Path) -> Path:
    save_weights(path, _arrays(), _meta())
    path.write_bytes(path.read_bytes()[:300])
    return path


def _forged_shape(path: Path) -> Path:
    """A member whose header declares 8 TB of float64 and holds 16 bytes."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    meta = io.BytesIO()
    np.save(meta, np.array(json.dumps(_meta())))
    with zipfile.ZipFile(path, "w") as z:
        z.writestr(f"{METADATA_KEY}.npy", meta.getvalue())
        z.writestr("W.npy", header.getvalue() + bytes(16))
        buf = io.BytesIO()
        np.save(buf, np.zeros(2))
        z.writestr("b.npy", buf.getvalue())
    return path


REJECTIONS: list[tuple[str, Callable[[Path], Path], str]] = [
    ("text file", lambda p: (p.write_text("hello, not a model\n"), p)[1], "not an .npz archive (starts with b'hell'"),
    ("empty file", lambda p: (p.write_bytes(b""), p)[1], "not an .npz archive (starts with b''"),
    ("npy file", _npy, r"not an .npz archive (starts with b'\x93NUM'"),
    ("truncated", _truncated, "corrupt .npz archive"),
    (
        "pickled object array",
        lambda p: _write_raw(
            p, {**_arrays(), "b": np.array([{"a": 1}], dtype=object), METADATA_KEY: np.array(json.dumps(_meta()))}, True
        ),
        "not readable without pickle",
    ),
    ("no metadata", lambda p: _write_raw(p, _arrays()), "missing key(s) ['metadata']; a test model file has"),
    (
        "missing key",
        lambda p: _write_raw(p, {"W": np.zeros(2), METADATA_KEY: np.array(json.dumps(_meta()))}),
        "missing key(s) ['b']; a test model has ['W', 'b', 'metadata']",
    ),
    (
        "unexpected key",
        lambda p: _with_metadata(p, np.array(json.dumps(_meta())), extra=np.zeros(1)),
        "unexpected key(s) ['extra']",
    ),
    (
        "float32",
        lambda p: _with_metadata(p, np.array(json.dumps(_meta())), W=np.zeros(2, dtype=np.float32)),
        "key 'W': dtype float32 given, float64 expected",
    ),
    (
        "int64",
        lambda p: _with_metadata(p, np.array(json.dumps(_meta())), b=np.zeros(2, dtype=np.int64)),
        "key 'b': dtype int64 given, float64 expected",
    ),
    ("metadata not a str", lambda p: _with_metadata(p, np.zeros(2)), "key 'metadata': dtype float64, shape (2,) given"),
    ("metadata str array", lambda p: _with_metadata(p, np.array(["{}", "{}"])), "shape (2,) given, a JSON str"),
    ("metadata not JSON", lambda p: _with_metadata(p, np.array("{not json")), "key 'metadata': not valid JSON"),
    ("metadata a list", lambda p: _with_metadata(p, np.array("[1, 2]")), "a JSON list given, an object expected"),
    (
        "metadata nested too deeply",
        lambda p: _with_metadata(p, np.array("[" * 100_000 + "]" * 100_000)),
        "key 'metadata': JSON nested too deeply",
    ),
    (
        "wrong format",
        lambda p: _with_metadata(p, np.array(json.dumps(_meta(format="other.model")))),
        "metadata: format 'other.model' version 3 given, 'workmate.test_model' version 3 expected (a test model)",
    ),
    (
        "wrong version",
        lambda p: _with_metadata(p, np.array(json.dumps(_meta(version=4)))),
        "format 'workmate.test_model' version 4 given",
    ),
    (
        "version as a string",
        lambda p: _with_metadata(p, np.array(json.dumps(_meta(version="3")))),
        "version '3' given",
    ),
    ("no format", lambda p: _with_metadata(p, np.array(json.dumps({"version": 3}))), "format None version 3 given"),
    ("forged array shape", _forged_shape, "key 'W': corrupt, or not readable without pickle (MemoryError"),
]


@pytest.mark.parametrize(("make", "fragment"), [r[1:] for r in REJECTIONS], ids=[r[0] for r in REJECTIONS])
def test_each_malformed_file_raises_the_callers_error(
    tmp_path: Path, make: Callable[[Path], Path], fragment: str
) -> None:
    path = make(tmp_path / "model.npz")
    with pytest.raises(WeightsError) as info:
        _load(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert fragment in message, message


def test_a_missing_file_or_a_directory_is_no_such_file(tmp_path: Path) -> None:
    for path in (tmp_path / "absent.npz", tmp_path):
        with pytest.raises(WeightsError, match="no such file"):
            _load(path)


def test_the_good_file_behind_every_rejection_loads(tmp_path: Path) -> None:
    """The rejections above come from the one change each makes: the unchanged file loads."""
    path = _with_metadata(tmp_path / "good.npz", np.array(json.dumps(_meta())))
    arrays, meta = _load(path)
    assert set(arrays) == KEYS and meta == _meta()

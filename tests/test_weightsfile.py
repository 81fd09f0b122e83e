"""Weights-only model files (workmate.weightsfile): the round trip and every rejection of an untrusted file.

The model loaders built on it (motion model, trajectory model) have their own file tests in test_motion.py and
test_prediction.py; these test the module's contract directly, with an error class of the caller's choosing.
"""

from __future__ import annotations

import io
import json
import math
import time
import tracemalloc
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workmate.errors import ConfigError, WorkmateError
from workmate.weightsfile import (
    METADATA_KEY,
    MODEL_LIMITS,
    ArchiveLimits,
    frozen_float64,
    load_weights,
    open_npz,
    save_weights,
    size_text,
)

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


def _npy_bytes(a: Any) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.asarray(a))
    return buf.getvalue()


def _npy_bytes_raw(header: str, data: bytes = b"") -> bytes:
    text = header.encode("latin1")
    text += b" " * ((-(10 + len(text) + 1)) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text + data


def _write_members(path: Path, members: dict[str, bytes], compress: int = zipfile.ZIP_STORED) -> Path:
    with zipfile.ZipFile(path, "w", compression=compress) as z:
        for name, data in members.items():
            z.writestr(name, data)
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
    (
        "forged array shape",
        _forged_shape,
        "key 'W': the header declares shape (1000000000000,) of float64 = 8,000,000,000,000 bytes (7.3 TiB), but the "
        "member holds 16 bytes of data",
    ),
    ("version true", lambda p: _with_metadata(p, np.array(json.dumps(_meta(version=True)))), "version True given"),
    (
        "metadata over the cap",
        lambda p: _with_metadata(p, np.array(json.dumps(_meta(pad=" " * 300_000)))),
        "key 'metadata': 1,200,",
    ),
    (
        "metadata header forged",
        lambda p: _write_members(
            p, {"metadata.npy": _npy_bytes_raw("{'descr': '<U100000000', 'fortran_order': False, 'shape': ()}")}
        ),
        "key 'metadata': the header declares shape () of <U100000000 = 400,000,000 bytes",
    ),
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


# -- the archive checks (open_npz) ---------------------------------------------------------------------------------

SMALL = ArchiveLimits("test file", max_file_bytes=4096, max_total_bytes=2048, max_member_bytes=1024, max_members=4,
                      max_ratio=10.0, ratio_free_bytes=256)  # fmt: skip


def _open(path: Path, limits: ArchiveLimits = SMALL) -> dict[str, np.ndarray]:
    with open_npz(path, limits, lambda message: WeightsError(f"{path}: {message}")) as archive:
        return {k: archive.read(k) for k in archive.headers}


ARCHIVE_REJECTIONS: list[tuple[str, Callable[[Path], Path], str]] = [
    ("file over the cap", lambda p: _write_members(p, {"a.npy": bytes(5000)}), "the file is 5,"),
    (
        "member over the cap",
        lambda p: _write_members(p, {"a.npy": _npy_bytes(np.arange(200.0))}, zipfile.ZIP_DEFLATED),
        "key 'a': 1,728 bytes (1.7 KiB) uncompressed; a test file member may be at most 1,024 bytes",
    ),
    (
        "total over the cap",
        lambda p: _write_members(p, {f"{k}.npy": _npy_bytes(np.arange(100.0)) for k in "abc"}, zipfile.ZIP_DEFLATED),
        "the members expand to more than 2,048 bytes (2.0 KiB) together",
    ),
    (
        "too many members",
        lambda p: _write_members(p, {f"{k}.npy": b"" for k in "abcde"}),
        "the archive lists 5 members; a test file may hold at most 4",
    ),
    (
        "compression ratio",
        lambda p: _write_members(p, {"a.npy": _npy_bytes(np.zeros(100))}, zipfile.ZIP_DEFLATED),
        "a zip bomb?); beyond 256 bytes a member may expand at most 10:1",
    ),
    ("not .npy", lambda p: _write_members(p, {"a.txt": b"x"}), "member 'a.txt': not a .npy array"),
    ("bzip2", lambda p: _write_members(p, {"a.npy": _npy_bytes(1.0)}, zipfile.ZIP_BZIP2), "compression method 12"),
    ("object dtype", lambda p: _write_members(p, {"a.npy": _npy_bytes_raw(_hdr("|O", (1,)), bytes(8))}), "pickle"),
    ("void dtype", lambda p: _write_members(p, {"a.npy": _npy_bytes_raw(_hdr("|V8", (1,)), bytes(8))}), "not allowed"),
    ("zero size", lambda p: _write_members(p, {"a.npy": _npy_bytes_raw(_hdr("<U0", (10**15,)))}), "zero-size items"),
    ("negative", lambda p: _write_members(p, {"a.npy": _npy_bytes_raw(_hdr("<f8", (-3,)))}), "negative dimension"),
    ("short data", lambda p: _write_members(p, {"a.npy": _npy_bytes_raw(_hdr("<f8", (2,)), bytes(15))}), "15 bytes"),
    ("bad magic", lambda p: _write_members(p, {"a.npy": b"\x93NUMPX\x01\x00"}), "not a .npy array"),
    ("header cut", lambda p: _write_members(p, {"a.npy": b"\x93NUMPY\x01\x00\x10"}), "header truncated"),
    (
        "header longer than the member",
        lambda p: _write_members(p, {"a.npy": b"\x93NUMPY\x01\x00\x00\x10{'descr'"}),
        "malformed .npy header",
    ),
]


def _hdr(descr: str, shape: tuple[int, ...]) -> str:
    return f"{{'descr': {descr!r}, 'fortran_order': False, 'shape': {shape}, }}"


@pytest.mark.parametrize(
    ("make", "fragment"), [r[1:] for r in ARCHIVE_REJECTIONS], ids=[r[0] for r in ARCHIVE_REJECTIONS]
)
def test_each_archive_fault_is_refused_before_reading(
    tmp_path: Path, make: Callable[[Path], Path], fragment: str
) -> None:
    path = make(tmp_path / "a.npz")
    with pytest.raises(WeightsError) as info:
        _open(path)
    assert str(info.value).startswith(f"{path}: ") and fragment in str(info.value), str(info.value)


def test_a_forged_terabyte_header_is_refused_at_once_without_allocating(tmp_path: Path) -> None:
    """10^12 float64 declared in a 16-byte member: refused from the header, in well under a second, and nothing of
    its size is allocated (tracemalloc sees numpy's allocations)."""
    path = _forged_shape(tmp_path / "model.npz")
    tracemalloc.start()
    t0 = time.perf_counter()
    with pytest.raises(WeightsError, match="7.3 TiB"):
        _load(path)
    seconds = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert seconds < 0.5 and peak < 5 * 2**20, (seconds, peak)


def test_a_zip_bomb_is_refused_from_its_directory(tmp_path: Path) -> None:
    """A member of 64 MiB of zeros deflates to ~64 KB (1000:1): refused from its ZipInfo, nothing inflated."""
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("W.npy", _npy_bytes_raw(_hdr("<f8", (8 * 2**20,))) + bytes(64 * 2**20))
    assert path.stat().st_size < 200_000
    tracemalloc.start()
    with pytest.raises(WeightsError, match=r"key 'W': .* \(1,0\d\d:1, a zip bomb\?\)"):
        _load(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 5 * 2**20, peak


@settings(max_examples=60, deadline=None)
@given(
    arrays=st.dictionaries(
        st.text(alphabet="abcxyz_", min_size=1, max_size=6),
        hnp.arrays(
            dtype=st.one_of(
                hnp.boolean_dtypes(), hnp.integer_dtypes(), hnp.floating_dtypes(), hnp.unicode_string_dtypes()
            ),
            shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
        ),
        max_size=4,
    ),
    fortran=st.booleans(),
    compressed=st.booleans(),
)
def test_checked_reading_returns_what_numpy_load_returns(
    tmp_path_factory: pytest.TempPathFactory, arrays: dict[str, np.ndarray], fortran: bool, compressed: bool
) -> None:
    """The reference: numpy's own loader on the same file. Same keys, dtypes, shapes, bytes, memory order."""
    path = tmp_path_factory.mktemp("npz") / "a.npz"
    arrays = {k: np.asfortranarray(a) if fortran else a for k, a in arrays.items()}
    with path.open("wb") as f:
        (np.savez_compressed if compressed else np.savez)(f, **arrays)
    mine = _open(path, MODEL_LIMITS)
    with np.load(path, allow_pickle=False) as z:
        ref = {k: z[k] for k in z.files}
    assert mine.keys() == ref.keys()
    for k, a in ref.items():
        assert mine[k].dtype == a.dtype and mine[k].shape == a.shape, k
        assert mine[k].flags.f_contiguous == a.flags.f_contiguous and mine[k].flags.writeable, k
        np.testing.assert_array_equal(mine[k], a)


def test_the_shipped_models_read_as_numpy_reads_them() -> None:
    root = Path(__file__).resolve().parents[1] / "src" / "workmate"
    for path in (root / "recognition/models/desktop_motion.npz", root / "prediction/models/desktop_trajectory.npz"):
        mine = _open(path, MODEL_LIMITS)
        with np.load(path, allow_pickle=False) as z:
            assert mine.keys() == set(z.files)
            for k in z.files:
                assert mine[k].tobytes() == z[k].tobytes() and mine[k].dtype == z[k].dtype, (path, k)


def test_archive_limits_validate_and_sizes_read_well() -> None:
    with pytest.raises(ConfigError, match="max_members 0 given"):
        ArchiveLimits("x", 1, 1, 1, max_members=0)
    with pytest.raises(ConfigError, match="max_ratio"):
        ArchiveLimits("x", 1, 1, 1, max_ratio=math.inf)
    with pytest.raises(ConfigError, match="kinds 'O'"):
        ArchiveLimits("x", 1, 1, 1, kinds="O")
    assert size_text(16) == "16 bytes"
    assert size_text(8 * 10**12) == "8,000,000,000,000 bytes (7.3 TiB)"
    assert size_text(1 << 30) == "1,073,741,824 bytes (1.0 GiB)"

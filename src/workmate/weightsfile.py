"""Untrusted ``.npz`` archives, checked before anything is allocated; weights-only model files built on them.

Every ``.npz`` a user hands the project (a model file, a recording, the card-task data) is read through
:func:`open_npz`, which checks, in this order and before any array is allocated:

1. the file: at most :attr:`ArchiveLimits.max_file_bytes` on disk, and a zip signature;
2. the zip's end record: at most :attr:`ArchiveLimits.max_members` members and a central directory of at most
   :data:`MAX_DIRECTORY_BYTES` (so a forged directory cannot make :mod:`zipfile` build millions of entries);
3. each member, from its :class:`zipfile.ZipInfo`: a ``KEY.npy`` name, not repeated, not encrypted, stored or
   deflated, at most :attr:`~ArchiveLimits.max_member_bytes` uncompressed, all members together at most
   :attr:`~ArchiveLimits.max_total_bytes`, and (a zip bomb) a member of more than
   :attr:`~ArchiveLimits.ratio_free_bytes` expanding at most :attr:`~ArchiveLimits.max_ratio` times;
4. each member's ``.npy`` header, read from its first bytes only (:func:`numpy.lib.format.read_magic`,
   ``read_array_header_1_0`` / ``_2_0``): format 1.0 or 2.0, a header of at most :data:`MAX_NPY_HEADER`
   characters, a plain dtype of an allowed kind (never ``object``: nothing is unpickled; no structured, sub-array or
   zero-size dtypes), non-negative dimensions, and the data size the header declares (shape x item size) equal to
   the bytes the member holds after its header. A header claiming 10^12 elements in a small member is refused
   here, in microseconds.

Only then may the caller look at :attr:`NpzArchive.headers` (keys, shapes, dtypes) and :meth:`NpzArchive.read`
the arrays it wants; reading allocates exactly the declared size and fills it from the member in chunks (the zip
member's CRC is checked at its end). A failure raises the caller's error (``error(message)``) naming the key and
what was given and allowed.

Model files (:func:`save_weights`, :func:`load_weights`) are ``.npz`` archives of float64 arrays plus one JSON
string of metadata, never a pickle, within :data:`MODEL_LIMITS`; :func:`load_weights` validates the metadata's
format and version (JSON nested at most as deep as Python's parser allows) and that the archive holds exactly the
expected keys, all float64, before reading a weight.
"""

from __future__ import annotations

import io
import json
import math
import struct
import warnings
import zipfile
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from workmate.errors import ConfigError

METADATA_KEY = "metadata"
MiB = 1 << 20
#: numpy's own limit on an ``.npy`` header (characters; ``max_header_size``): the header of any array here is ~128.
MAX_NPY_HEADER = 10_000
#: Largest central directory read (bytes): ~10,000 entries; an .npz of N arrays needs about 100 N bytes.
MAX_DIRECTORY_BYTES = 1 * MiB
#: dtype kinds by name, for messages.
KIND_NAMES = {"b": "bool", "i": "int", "u": "unsigned int", "f": "float", "U": "unicode str", "S": "bytes"}
#: What reading an untrusted zip may raise (zlib.error: a corrupt deflate stream; struct.error: a short record).
_READ_ERRORS = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error, struct.error,
                NotImplementedError, RuntimeError, MemoryError, OverflowError)  # fmt: skip
_ZIP_SIGNATURES = (b"PK\x03\x04", b"PK\x05\x06")  # an archive with members; an empty archive
_CHUNK = 4 * MiB


@dataclass(frozen=True)
class ArchiveLimits:
    """Caps on an untrusted ``.npz`` (bytes unless said otherwise); each is named in the error that enforces it.

    ``what`` names the kind of file in messages ("model file", "recording").
    """

    what: str
    max_file_bytes: int
    max_total_bytes: int
    max_member_bytes: int
    max_members: int = 64
    max_ratio: float = 100.0
    ratio_free_bytes: int = 1 * MiB
    kinds: str = "biufU"

    def __post_init__(self) -> None:
        for name in ("max_file_bytes", "max_total_bytes", "max_member_bytes", "max_members", "ratio_free_bytes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"ArchiveLimits: {name} {value!r} given, an int >= 1 expected")
        if not (isinstance(self.max_ratio, int | float) and math.isfinite(self.max_ratio) and self.max_ratio >= 1):
            raise ConfigError(f"ArchiveLimits: max_ratio {self.max_ratio!r} given, a finite number >= 1 expected")
        if not self.kinds or set(self.kinds) - set(KIND_NAMES):
            raise ConfigError(f"ArchiveLimits: kinds {self.kinds!r} given, letters of {''.join(KIND_NAMES)} expected")


#: A model file: the shipped ones are 98 KB and 143 KB; 256 MiB holds an LSTM of ~2,800 hidden units or a
#: 16-layer network of 1,000-wide layers. Trained weights do not compress (a real model's ratio is ~1.1).
MODEL_LIMITS = ArchiveLimits(
    "model file", max_file_bytes=256 * MiB, max_total_bytes=256 * MiB, max_member_bytes=256 * MiB
)
#: Largest metadata string of a model file (bytes, 4 per character): a real one is ~2 KB.
MAX_METADATA_BYTES = 1 * MiB


@dataclass(frozen=True)
class ArrayHeader:
    """What an ``.npy`` member's header declares: its shape, dtype and order, the element count and data bytes."""

    key: str
    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    fortran_order: bool
    size: int
    nbytes: int
    offset: int  # bytes of magic and header before the data


def size_text(n: int) -> str:
    """``n`` bytes, exactly and (from 1 KiB) in binary units: ``'8,000,000,000,000 bytes (7.3 TiB)'``."""
    if n < 1024:
        return f"{n} bytes"
    value = n / 1024.0
    units = ["KiB", "MiB", "GiB", "TiB", "PiB", "EiB"]
    while value >= 1024.0 and len(units) > 1:
        value /= 1024.0
        units.pop(0)
    return f"{n:,} bytes ({value:.1f} {units[0]})"


class NpzArchive:
    """An ``.npz`` that passed every check of :func:`open_npz`: its members' headers, and their data on demand."""

    def __init__(
        self,
        zf: zipfile.ZipFile,
        infos: dict[str, zipfile.ZipInfo],
        headers: dict[str, ArrayHeader],
        error: Callable[[str], Exception],
    ) -> None:
        self._zf, self._infos, self.headers, self._error = zf, infos, headers, error

    def __enter__(self) -> NpzArchive:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        self._zf.close()

    def read(self, key: str) -> np.ndarray[Any, Any]:
        """The array of ``key``: allocated at its declared (checked) size and filled from the member."""
        h = self.headers[key]
        flat = np.empty(h.size, dtype=h.dtype)
        buf = flat.view(np.uint8).reshape(-1).data
        try:
            with self._zf.open(self._infos[key]) as member:
                member.read(h.offset)  # the header, checked by open_npz (at most MAX_NPY_HEADER + 12 bytes)
                pos = 0
                while pos < h.nbytes:
                    chunk = member.read(min(_CHUNK, h.nbytes - pos))
                    if not chunk:
                        break
                    buf[pos : pos + len(chunk)] = chunk
                    pos += len(chunk)
                member.read(1)  # at the member's end: zipfile checks its CRC-32
        except _READ_ERRORS as exc:
            raise self._error(f"key {key!r}: corrupt ({type(exc).__name__}: {exc})") from None
        if pos < h.nbytes:
            raise self._error(f"key {key!r}: corrupt ({size_text(h.nbytes - pos)} of its data missing)")
        if h.fortran_order:
            return flat.reshape(h.shape[::-1]).transpose()
        return flat.reshape(h.shape)


def open_npz(path: str | Path, limits: ArchiveLimits, error: Callable[[str], Exception]) -> NpzArchive:
    """Open an untrusted ``.npz`` and check everything the module docstring lists; nothing is allocated for data.

    ``error(message)`` builds the exception to raise (the message does not name the file: ``error`` should).
    The caller checks that the file exists; a directory or an unreadable file is an error here.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        with p.open("rb") as f:
            signature = f.read(4)
            if size > limits.max_file_bytes:
                raise error(
                    f"the file is {size_text(size)}; a {limits.what} may be at most {size_text(limits.max_file_bytes)}"
                )
            if signature[:4] == b"\x93NUM":
                raise error(
                    f"not an .npz archive (starts with {signature!r}: a single .npy array, not an archive of named "
                    "arrays; allowed: an .npz written by numpy.savez)"
                )
            if signature not in _ZIP_SIGNATURES:
                raise error(f"not an .npz archive (starts with {signature!r}, not the zip signature b'PK\\x03\\x04')")
            _check_end_record(f, limits, error)
    except OSError as exc:
        raise error(f"cannot be read ({exc})") from None
    try:
        zf = zipfile.ZipFile(p)
    except _READ_ERRORS as exc:
        raise error(f"corrupt .npz archive ({type(exc).__name__}: {exc})") from None
    try:
        infos = _check_members(zf, limits, error)
        headers = {key: _header(zf, key, info, limits, error) for key, info in infos.items()}
    except BaseException:
        zf.close()
        raise
    return NpzArchive(zf, infos, headers, error)


def _check_end_record(f: Any, limits: ArchiveLimits, error: Callable[[str], Exception]) -> None:
    end_record = getattr(zipfile, "_EndRecData", None)  # the record zipfile itself reads first (zip64 too)
    if end_record is None:
        return
    try:
        end = end_record(f)
    except _READ_ERRORS as exc:
        raise error(f"corrupt .npz archive (its end record: {type(exc).__name__}: {exc})") from None
    if end is None:
        raise error("corrupt .npz archive (no end-of-central-directory record: truncated, or not a zip)")
    entries, directory = int(end[4]), int(end[5])
    if entries > limits.max_members:
        raise error(f"the archive lists {entries:,} members; a {limits.what} may hold at most {limits.max_members}")
    if directory > MAX_DIRECTORY_BYTES:
        raise error(
            f"the archive's central directory is {size_text(directory)}; at most {size_text(MAX_DIRECTORY_BYTES)} "
            f"allowed ({limits.max_members} members with their names)"
        )


def _check_members(
    zf: zipfile.ZipFile, limits: ArchiveLimits, error: Callable[[str], Exception]
) -> dict[str, zipfile.ZipInfo]:
    members = zf.infolist()
    if len(members) > limits.max_members:
        raise error(
            f"the archive holds {len(members):,} members; a {limits.what} may hold at most {limits.max_members}"
        )
    infos: dict[str, zipfile.ZipInfo] = {}
    total = 0
    for info in members:
        name = info.filename
        if not name.endswith(".npy"):
            raise error(f"member {name!r}: not a .npy array; an .npz holds only KEY.npy members")
        key = name[: -len(".npy")]
        if key in infos:
            raise error(f"member {name!r} appears twice; each key may appear once")
        if info.flag_bits & 0x1:
            raise error(f"key {key!r}: an encrypted member; allowed: unencrypted (numpy.savez)")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise error(
                f"key {key!r}: compression method {info.compress_type}; allowed: stored (numpy.savez) or deflated "
                "(numpy.savez_compressed)"
            )
        if info.file_size > limits.max_member_bytes:
            raise error(
                f"key {key!r}: {size_text(info.file_size)} uncompressed; a {limits.what} member may be at most "
                f"{size_text(limits.max_member_bytes)}"
            )
        total += info.file_size
        if total > limits.max_total_bytes:
            raise error(
                f"the members expand to more than {size_text(limits.max_total_bytes)} together; a {limits.what} "
                f"may hold at most that"
            )
        infos[key] = info
    for key, info in infos.items():  # after the totals: a bomb of many members is named as such
        ratio = info.file_size / max(info.compress_size, 1)
        if info.file_size > limits.ratio_free_bytes and ratio > limits.max_ratio:
            raise error(
                f"key {key!r}: {size_text(info.compress_size)} that expands to {size_text(info.file_size)} "
                f"({ratio:,.0f}:1, a zip bomb?); beyond {size_text(limits.ratio_free_bytes)} a member may expand at "
                f"most {limits.max_ratio:g}:1"
            )
    return infos


def _header(
    zf: zipfile.ZipFile, key: str, info: zipfile.ZipInfo, limits: ArchiveLimits, error: Callable[[str], Exception]
) -> ArrayHeader:
    allowed = ", ".join(KIND_NAMES[k] for k in limits.kinds)
    try:
        with zf.open(info) as member:
            head = member.read(min(info.file_size, 6 + 2 + 4 + MAX_NPY_HEADER + 64))
    except _READ_ERRORS as exc:
        raise error(f"key {key!r}: corrupt ({type(exc).__name__}: {exc})") from None
    fp = io.BytesIO(head)
    try:
        version = np.lib.format.read_magic(fp)
    except ValueError:
        raise error(f"key {key!r}: not a .npy array (starts with {head[:6]!r}, not b'\\x93NUMPY')") from None
    if version not in ((1, 0), (2, 0)):
        raise error(f"key {key!r}: .npy format version {version[0]}.{version[1]}; allowed: 1.0, 2.0")
    length_format = "<H" if version == (1, 0) else "<I"
    length_bytes = head[fp.tell() : fp.tell() + struct.calcsize(length_format)]
    if len(length_bytes) < struct.calcsize(length_format):
        raise error(f"key {key!r}: .npy header truncated ({len(head)} bytes in the member)")
    (header_length,) = struct.unpack(length_format, length_bytes)
    if header_length > MAX_NPY_HEADER:
        raise error(
            f"key {key!r}: .npy header of {header_length:,} bytes; at most {MAX_NPY_HEADER:,} allowed (numpy's "
            "limit; a real header is ~128)"
        )
    read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
    try:
        with warnings.catch_warnings():  # a Python 2 header is read after filtering, with a warning: not printed
            warnings.simplefilter("ignore")
            shape, fortran_order, dtype = read_header(fp, max_header_size=MAX_NPY_HEADER)
    except Exception as exc:  # the header is untrusted text: literal_eval and tokenize raise many kinds
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise error(f"key {key!r}: malformed .npy header ({text[:200]})") from None
    if dtype.hasobject:
        raise error(
            f"key {key!r}: dtype {dtype} (Python objects) is not readable without pickle, and nothing is unpickled; "
            f"allowed: {allowed}"
        )
    if dtype.names is not None or dtype.subdtype is not None or dtype.kind not in limits.kinds:
        raise error(f"key {key!r}: dtype {dtype} is not allowed; allowed: {allowed} (plain, not structured)")
    if dtype.itemsize == 0:
        raise error(f"key {key!r}: dtype {dtype.str} has zero-size items; allowed: {allowed} with a size")
    if any(d < 0 for d in shape):
        raise error(f"key {key!r}: shape {shape} has a negative dimension")
    count = math.prod(shape)
    nbytes = count * dtype.itemsize
    held = info.file_size - fp.tell()
    if nbytes != held:
        raise error(
            f"key {key!r}: the header declares shape {shape} of {dtype} = {size_text(nbytes)}, but the member holds "
            f"{size_text(held)} of data; the two must agree"
        )
    return ArrayHeader(key, tuple(shape), dtype, bool(fortran_order), count, nbytes, fp.tell())


# -- model files -----------------------------------------------------------------------------------------------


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
    limits: ArchiveLimits = MODEL_LIMITS,
) -> tuple[dict[str, np.ndarray[Any, Any]], dict[str, Any]]:
    """The arrays and the metadata of a file written by :func:`save_weights`.

    ``expected_keys(metadata)`` gives the array keys the file must hold (it may raise ``error`` for bad
    metadata); ``error(message)`` builds the exception to raise (its message should start with the path).
    Every check (archive, headers, metadata, key set, dtypes) runs before a weight is read.
    """
    p = Path(path)
    if not p.is_file():
        raise error("no such file")
    with open_npz(p, limits, error) as archive:
        heads = archive.headers
        if METADATA_KEY not in heads:
            raise error(f"missing key(s) [{METADATA_KEY!r}]; a {kind} file has a {METADATA_KEY!r} key")
        h = heads[METADATA_KEY]
        if h.dtype.kind != "U" or h.shape != ():
            raise error(f"key {METADATA_KEY!r}: dtype {h.dtype}, shape {h.shape} given, a JSON str expected")
        if h.nbytes > MAX_METADATA_BYTES:
            raise error(
                f"key {METADATA_KEY!r}: {size_text(h.nbytes)} of metadata; at most {size_text(MAX_METADATA_BYTES)} "
                "allowed (a real one is a few KB)"
            )
        metadata = _metadata(archive.read(METADATA_KEY), kind, file_format, version, error)
        expected = expected_keys(metadata) | {METADATA_KEY}
        keys = set(heads)
        if expected - keys:
            raise error(f"missing key(s) {sorted(expected - keys)}; a {kind} has {sorted(expected)}")
        if keys - expected:
            raise error(f"unexpected key(s) {sorted(keys - expected)}; a {kind} has {sorted(expected)}")
        names = sorted(expected - {METADATA_KEY})
        for key in names:
            if heads[key].dtype != np.float64:
                raise error(f"key {key!r}: dtype {heads[key].dtype} given, float64 expected")
        arrays = {key: archive.read(key) for key in names}
    return arrays, metadata


def _metadata(
    arr: np.ndarray[Any, Any], kind: str, file_format: str, version: int, error: Callable[[str], Exception]
) -> dict[str, Any]:
    try:
        meta = json.loads(str(arr[()]))
    except ValueError as exc:
        raise error(f"key {METADATA_KEY!r}: not valid JSON ({exc})") from exc
    except RecursionError:
        raise error(f"key {METADATA_KEY!r}: JSON nested too deeply to read; metadata is a few levels deep") from None
    if not isinstance(meta, dict):
        raise error(f"key {METADATA_KEY!r}: a JSON {type(meta).__name__} given, an object expected")
    given = meta.get("version")
    if meta.get("format") != file_format or type(given) is not int or given != version:  # True == 1: not a version
        raise error(
            f"metadata: format {meta.get('format')!r} version {meta.get('version')!r} given, "
            f"{file_format!r} version {version} expected (a {kind})"
        )
    return meta

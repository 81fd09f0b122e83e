"""Output locations, checked before a command does any work (issue 12: no run is wasted on a path it cannot write).

:func:`claim` takes every output a command will write and refuses, with one :class:`OutputPathError` naming the
option, the path and what is allowed, before anything is computed:

- a file output (``--mcap``, ``--log``, ``--record``, a model's ``--out``) that is a folder, or a device, pipe or
  dangling link; an existing file, unless ``force``; a name the file system cannot hold (a part over 255 bytes);
  a suffix the writer cannot produce (``--record`` must be ``.npz``);
- a folder output (a report's ``--out``) that is a file; a folder holding one of the report's files that is not a
  previous report of the same command (its own JSON, ``files[0]``, is missing or is not a JSON object), unless
  ``force``; a report file that is a folder (even with ``force``);
- a missing parent that cannot be created (a file in its way, no write permission);
- two outputs naming the same path, or an output naming one of the command's inputs.

Missing parent folders are created by :meth:`Claim.prepare`, once everything else has been checked, so that a
refused command leaves nothing behind. A claim remembers what was on disk, so :meth:`Claim.written` can say what
the command wrote by the time it stopped (after Ctrl-C or SIGTERM, say).
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from workmate.errors import WorkmateError

#: The longest name of one path part most file systems take (bytes), and of a whole path (Linux PATH_MAX).
NAME_MAX, PATH_MAX = 255, 4096


class OutputPathError(WorkmateError, ValueError):
    """An output path a command was given cannot be written as asked (the message names the option and path)."""


@dataclass(frozen=True)
class Output:
    """One output of a command: ``option`` (``"--mcap"``), ``path``, ``what`` it is (``"MCAP log"``).

    ``files``: for a folder output, the files the command writes into it; ``files[0]`` is the report's own JSON,
    by which a previous report of the same command is recognised (and refreshed without ``force``).
    ``suffixes``: for a file output, the suffixes allowed (lower case, with the dot); empty: any."""

    option: str
    path: Path
    what: str
    files: tuple[str, ...] = ()
    suffixes: tuple[str, ...] = ()

    @property
    def folder(self) -> bool:
        return bool(self.files)


_Stat = tuple[int, int, int] | None  # (inode, size, mtime ns) or absent


def _stat(path: Path) -> _Stat:
    try:
        s = path.stat()
    except OSError:
        return None
    return (s.st_ino, s.st_size, s.st_mtime_ns)


@dataclass
class Claim:
    """The outputs a command was allowed to write, and what was on disk when it was allowed."""

    command: str
    outputs: tuple[Output, ...]
    _before: dict[Path, _Stat] = field(default_factory=dict)

    def _targets(self) -> Iterable[tuple[Output, Path]]:
        for out in self.outputs:
            if out.folder:
                yield from ((out, out.path / name) for name in out.files)
            else:
                yield out, out.path

    def prepare(self) -> None:
        """Create the missing parent folders (and report folders)."""
        for out in self.outputs:
            folder = out.path if out.folder else out.path.parent
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise OutputPathError(
                    f"{out.option} {out.path}: cannot create the folder {folder} ({e.strerror})"
                ) from e

    def snapshot(self) -> None:
        """Remember what is on disk now (done by :func:`claim`): :meth:`written` compares with it."""
        self._before = {p: _stat(p) for _, p in self._targets()}

    def written(self) -> list[tuple[str, Path]]:
        """``(what, path)`` of every output file written or changed since :meth:`prepare`."""
        done = []
        for out, p in self._targets():
            now = _stat(p)
            if now is not None and now != self._before.get(p):
                done.append((out.what if not out.folder else f"{out.what} file", p))
        return done


def _looks_like_json_object(path: Path) -> bool:
    try:
        with path.open("rb") as f:
            head = f.read(4096).lstrip()
    except OSError:
        return False
    return head.startswith(b"{")


def _check_name(out: Output) -> None:
    text = os.fsencode(out.path)
    if len(text) >= PATH_MAX:
        raise OutputPathError(f"{out.option}: the path is {len(text)} bytes long; allowed: under {PATH_MAX}")
    for part in out.path.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise OutputPathError(
                f"{out.option} {str(out.path)[:80]}...: a name of {len(os.fsencode(part))} bytes in the path; "
                f"allowed: at most {NAME_MAX} bytes per name"
            )


def _check_parent(out: Output, folder: Path) -> None:
    """The first existing ancestor of ``folder`` must be a folder this process can write in."""
    a = folder
    while not a.exists() and not a.is_symlink():
        if a.parent == a:
            break
        a = a.parent
    if not a.is_dir():
        kind = "a dangling link" if a.is_symlink() and not a.exists() else "a file"
        raise OutputPathError(
            f"{out.option} {out.path}: cannot create it: {a} is {kind}, not a folder; name a path in a folder"
        )
    if not os.access(a, os.W_OK | os.X_OK):
        raise OutputPathError(f"{out.option} {out.path}: cannot write in the folder {a} (permission denied)")


def _check_file(out: Output, force: bool) -> None:
    p = out.path
    if out.suffixes and p.suffix.lower() not in out.suffixes:
        raise OutputPathError(
            f"{out.option} {p}: a {out.what} is written as {' or '.join(out.suffixes)}; got {p.suffix or 'no suffix'!r}"
        )
    if p.is_dir():
        raise OutputPathError(f"{out.option} {p}: is a folder; a file name is expected (the {out.what})")
    if p.is_symlink() and not p.exists():
        raise OutputPathError(f"{out.option} {p}: is a dangling symbolic link; give a file name")
    if p.exists():
        mode = p.stat().st_mode
        if stat.S_ISCHR(mode) and os.path.samefile(p, os.devnull):
            return
        if not stat.S_ISREG(mode):
            raise OutputPathError(f"{out.option} {p}: is not a regular file (a device, pipe or socket)")
        if not force:
            raise OutputPathError(f"{out.option} {p}: the file exists; pass --force to replace it")
        if not os.access(p, os.W_OK):
            raise OutputPathError(f"{out.option} {p}: the file exists and cannot be written (permission denied)")
        return
    _check_parent(out, p.parent)


def _check_folder(out: Output, command: str, force: bool) -> None:
    d = out.path
    if d.exists() and not d.is_dir():
        raise OutputPathError(f"{out.option} {d}: is a file; a folder is expected, for {', '.join(out.files)}")
    if not d.exists():
        if d.is_symlink():
            raise OutputPathError(f"{out.option} {d}: is a dangling symbolic link; give a folder")
        _check_parent(out, d)
        return
    for name in out.files:
        if (d / name).is_dir():
            raise OutputPathError(f"{out.option} {d}: {d / name} is a folder where the report writes a file")
    present = [name for name in out.files if (d / name).exists()]
    own = _looks_like_json_object(d / out.files[0])
    if present and not own and not force:
        raise OutputPathError(
            f"{out.option} {d}: the folder holds {', '.join(present)} and is not a previous `workmate {command}` "
            f"report (no {out.files[0]} of one); pass --force to replace, or give another folder"
        )
    if not os.access(d, os.W_OK | os.X_OK):
        raise OutputPathError(f"{out.option} {d}: cannot write in this folder (permission denied)")


def _key(path: Path) -> Path:
    try:
        return path.resolve(strict=False)
    except (OSError, RuntimeError):  # a symlink loop: compare as given
        return path.absolute()


def claim(
    command: str,
    outputs: Sequence[Output | None],
    *,
    force: bool = False,
    inputs: Sequence[tuple[str, Path | None]] = (),
) -> Claim:
    """Check every output of ``command`` (``None`` entries: not asked for) before any work; see the module
    docstring for the rules. ``inputs``: ``(option, path)`` of the files the command reads, which no output may
    name. Call :meth:`Claim.prepare` to create the missing folders.

    Raises:
        OutputPathError: the first output that cannot be written as asked.
    """
    given = tuple(o for o in outputs if o is not None)
    seen: dict[Path, str] = {}
    for out in given:
        _check_name(out)
        if out.folder:
            _check_folder(out, command, force)
        else:
            _check_file(out, force)
        targets = [out.path / name for name in out.files] if out.folder else [out.path]
        for t in targets:
            k = _key(t)
            if k in seen and str(k) != os.devnull:
                raise OutputPathError(f"{seen[k]} and {out.option} name the same file {t}; give each its own")
            seen[k] = out.option
    for option, path in inputs:
        if path is None:
            continue
        k = _key(path)
        if k in seen and str(k) != os.devnull:
            raise OutputPathError(f"{seen[k]} {path}: is also the input {option}; write the output elsewhere")
    done = Claim(command, given)
    done.snapshot()
    return done


class InputPathError(WorkmateError, ValueError):
    """An input path a command was given is not a readable file (the message names the option and path)."""


def check_input(option: str, path: Path | None, what: str, *, missing_ok: bool = False) -> None:
    """Refuse, before any work, an input file (``what``: "motion model") that is missing (unless ``missing_ok``:
    the command then says it skips), a folder, or not readable. ``None``: not given."""
    if path is None:
        return
    if path.is_dir():
        raise InputPathError(f"{option} {path}: is a folder; a file is expected (the {what})")
    if not path.exists():
        if missing_ok:
            return
        raise InputPathError(f"{option} {path}: no such file (the {what})")
    if not os.access(path, os.R_OK):
        raise InputPathError(f"{option} {path}: cannot be read (permission denied)")

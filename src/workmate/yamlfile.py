"""Reading the project's YAML files (tasks, scenes): built-in by name or a path, untrusted input throughout.

Parsing is YAML's safe subset (``yaml.safe_load``'s types: strings, numbers, booleans, null, dates, lists and
mappings), built from the parser's events in one pass that checks, as it goes, every limit an untrusted file needs:

* the file's size, before it is read (:data:`MAX_FILE_BYTES`);
* control characters (NUL, escape, ...), before it is parsed, and in quoted values after their escapes;
* the document's size in nodes with every alias expanded (:data:`MAX_NODES`: a "billion laughs" of a few lines
  becomes gigabytes once a validator or an error message walks it) and its depth (:data:`MAX_DEPTH`), aliases
  included; an alias of a node inside itself (a recursive structure) is refused;
* mapping keys: plain values only (a list or mapping as a key, ``? [a]``, is refused), each once (plain YAML
  silently keeps the last of a duplicate key), no merge keys (``<<``);
* integers of at most :data:`MAX_INT_DIGITS` digits (Python refuses to convert 4,300 or more);
* tags: only the safe ones (``!!python/...`` and unknown tags are refused; nothing is ever executed).

Nothing recurses on the document (its depth does not matter to the reader), and every problem raises the caller's
:class:`~workmate.errors.FileFormatError` subclass naming the file, with one line saying what is wrong and where
(line and column). :func:`brief` and :func:`name_list` keep what a message shows of a given value short.
"""

from __future__ import annotations

import re
import reprlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from yaml.events import (
    AliasEvent,
    DocumentEndEvent,
    MappingEndEvent,
    MappingStartEvent,
    ScalarEvent,
    SequenceEndEvent,
    SequenceStartEvent,
    StreamEndEvent,
)
from yaml.nodes import ScalarNode

from workmate.errors import FileFormatError, WorkmateError

#: Largest file accepted, in bytes. The built-in task and scene files have 3-6 kB; a chain of 10,000 subtasks,
#: each with its own action, duration and precedence pair, is about 1 MB (170,000 nodes, read in 0.3 s with
#: libyaml's parser, about 2 us a node; PyYAML's own parser, used without libyaml, is about 10 times slower). A
#: larger file is refused before it is read: a 10 MB file took 50 s to parse before this limit.
MAX_FILE_BYTES = 2 * 2**20

#: Largest document accepted, in YAML nodes (scalars, lists, mappings) with every alias expanded. The built-in
#: files have a few hundred; a chain of 10,000 subtasks with their actions about 170,000.
MAX_NODES = 200_000

#: Deepest nesting accepted (a value inside a list inside a mapping ... counts one level each, through aliases
#: too). A task file is 5 levels deep at most (``subtasks.<name>.steps[i].action``), a scene file 4.
MAX_DEPTH = 32

#: Longest integer accepted, in digits: no count or limit of the project needs more than 13 (10^12), and Python
#: refuses to convert integers of 4,300 digits or more.
MAX_INT_DIGITS = 30

#: At most this many characters of a given value appear in an error message.
SHOWN_CHARS = 200

#: Characters allowed in a file: YAML's c-printable set (as PyYAML's reader checks it) without NEL (U+0085, a C1
#: control character), so that only a double-quoted value's escapes can bring a control character in.
_NOT_PRINTABLE = re.compile("[^\x09\x0a\x0d\x20-\x7e\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")
#: Characters refused in a value after its escapes: control characters other than tab and newline.
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")

_STR = "tag:yaml.org,2002:str"
_INT = "tag:yaml.org,2002:int"
_MERGE = "tag:yaml.org,2002:merge"
_SEQ = "tag:yaml.org,2002:seq"
_MAP = "tag:yaml.org,2002:map"


# -- short messages ----------------------------------------------------------------------------------------------

_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxlist = _repr.maxtuple = _repr.maxset = _repr.maxfrozenset = _repr.maxdeque = 6
_repr.maxdict = 4
_repr.maxstring = SHOWN_CHARS
_repr.maxother = SHOWN_CHARS


def brief(value: object, limit: int = SHOWN_CHARS) -> str:
    """``repr(value)`` cut to at most ``limit`` characters, without walking more of ``value`` than it shows.

    A deeply nested or alias-expanded value shows its first few levels and elements; an integer too long to
    print shows its number of digits.
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        text = f"<an integer of {len(str(value)) if value.bit_length() < 4000 else 'over 1,200'} digits>"
    else:
        try:
            text = _repr.repr(value)
        except Exception:  # a value whose repr fails: its type is still worth showing
            text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: max(limit - 3, 0)] + "..."


def name_list(names: Iterable[object], limit: int = 20, sort: bool = True) -> str:
    """Names joined by commas (sorted unless ``sort`` is False), at most ``limit`` of them and each cut short.

    ``(none declared)`` for no names; ``..., and 9,980 more`` past the limit.
    """
    items = [str(n) for n in names]
    if sort:
        items.sort()
    shown = [s if len(s) <= 60 else s[:57] + "..." for s in items[:limit]]
    more = len(items) - len(shown)
    return (", ".join(shown) + (f", and {more:,} more" if more else "")) or "(none declared)"


# -- the reader --------------------------------------------------------------------------------------------------


class _Refused(WorkmateError, ValueError):
    """A document the reader refuses (internal: :func:`read_yaml` raises the caller's error with its message)."""


class _Syntax(_Refused):
    """A document that is not YAML at all (the parser's own error)."""


def _at(mark: Any) -> str:
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "an unknown position"


class _Values(yaml.constructor.SafeConstructor, yaml.resolver.Resolver):
    """``safe_load``'s scalar types and implicit tags (the reader builds lists and mappings itself)."""


#: First characters of a plain scalar that may resolve to something other than a string (a number, a boolean,
#: null, a date, ...): every other plain scalar, and every quoted one, is a string without asking the resolver.
_MAY_RESOLVE = frozenset(k for k in _Values.yaml_implicit_resolvers if k)
assert None not in _Values.yaml_implicit_resolvers and not _Values.yaml_path_resolvers  # what the shortcut needs


@dataclass(slots=True)
class _Open:
    """A list or mapping being read: its value, its expanded size and height so far, its pending key."""

    value: Any
    is_map: bool
    anchor: str | None
    mark: Any
    size: int = 1
    height: int = 1
    key: Any = None
    has_key: bool = False


_IN_PROGRESS = object()


def _parser(text: str) -> Any:
    """An event source: libyaml's parser when PyYAML has it (about 20 times faster), else PyYAML's own."""
    if getattr(yaml, "__with_libyaml__", False):
        from yaml.cyaml import CParser  # type: ignore[attr-defined]

        return CParser(text)
    return yaml.SafeLoader(text)


def _scalar(values: _Values, event: Any, kind: str) -> object:
    bad = _CONTROL.search(event.value) if event.style == '"' else None  # only escapes bring control characters
    if bad is not None:
        raise _Refused(
            f"control character U+{ord(bad.group()):04X} in a value at {_at(event.start_mark)}; {kind} files hold "
            "text (tabs and newlines are the only control characters allowed)"
        )
    tag = event.tag
    value = event.value
    if tag is None or tag == "!":
        if not event.implicit[0] or (value and value[0] not in _MAY_RESOLVE):
            return value  # a quoted scalar, or a plain one no resolver claims: a string
        tag = values.resolve(ScalarNode, value, event.implicit)  # type: ignore[no-untyped-call]
    if tag == _STR:
        return value
    if tag == _INT and len(event.value.lstrip("+-").replace("_", "")) > MAX_INT_DIGITS:
        digits = len(event.value.lstrip("+-").replace("_", ""))
        raise _Refused(
            f"an integer of {digits:,} digits at {_at(event.start_mark)}; at most {MAX_INT_DIGITS} digits allowed"
        )
    if tag == _MERGE:
        raise _Refused(f"merge keys (<<) are not supported ({_at(event.start_mark)}); write the fields out")
    construct = values.yaml_constructors.get(tag)
    if construct is None or tag.startswith("tag:yaml.org,2002:python/"):
        raise _Refused(_unsupported(tag, "value", event.start_mark, kind))
    node = ScalarNode(tag, event.value, event.start_mark, event.end_mark, style=event.style)
    try:
        return construct(values, node)
    except yaml.YAMLError:
        raise
    except (ValueError, TypeError, KeyError, AttributeError, OverflowError, IndexError):
        raise _Refused(
            f"{brief(event.value, 60)} at {_at(event.start_mark)} is not a valid {tag.rsplit(':', 1)[-1]}"
        ) from None


def _collection_tag(event: Any, default: str, kind: str) -> None:
    tag = event.tag
    if tag is not None and tag != "!" and tag != default:
        raise _Refused(_unsupported(tag, "list" if default == _SEQ else "mapping", event.start_mark, kind))


def _unsupported(tag: str, what: str, mark: Any, kind: str) -> str:
    shown = "!!" + tag[len("tag:yaml.org,2002:") :] if tag.startswith("tag:yaml.org,2002:") else tag
    return (
        f"unsupported tag {brief(shown, 80)} on a {what} at {_at(mark)}; {kind} files hold plain values, lists and "
        "mappings (no tags)"
    )


def _read_document(text: str, kind: str) -> object:
    """The document in ``text`` (None when empty), every limit checked as it is read; :class:`_Refused` if not."""
    bad = _NOT_PRINTABLE.search(text)
    if bad is not None:
        i = bad.start()
        line = text.count("\n", 0, i) + 1
        column = i - (text.rfind("\n", 0, i) + 1) + 1
        code = ord(bad.group())
        what = " (NUL)" if code == 0 else ""
        raise _Refused(
            f"control character U+{code:04X}{what} at line {line}, column {column}; {kind} files are text "
            "(tabs and newlines are the only control characters allowed)"
        )
    parser = _parser(text)
    values = _Values()
    try:
        parser.get_event()  # StreamStartEvent
        if parser.check_event(StreamEndEvent):
            return None  # no document at all (an empty file, or only comments)
        parser.get_event()  # DocumentStartEvent
        anchors: dict[str, Any] = {}
        stack: list[_Open] = []
        expanded = 0  # nodes read so far, every alias counted as the whole node it stands for
        get_event, may_resolve = parser.get_event, _MAY_RESOLVE
        while True:
            event: Any = get_event()
            cls = type(event)
            if cls is ScalarEvent:
                expanded += 1
                raw = event.value
                if event.tag is None and event.anchor is None and (not event.implicit[0] or raw[:1] not in may_resolve):
                    value: Any = raw  # the common case, a string: no resolver, no constructor
                    if event.style == '"' and _CONTROL.search(raw):
                        _scalar(values, event, kind)  # raises, naming the character
                else:
                    value = _scalar(values, event, kind)
                    if event.anchor is not None:
                        _anchor(anchors, event, (value, 1, 1, True))
                size = height = 1
                is_scalar = True
            elif cls is SequenceStartEvent or cls is MappingStartEvent:
                expanded += 1
                is_map = cls is MappingStartEvent
                _collection_tag(event, _MAP if is_map else _SEQ, kind)
                if len(stack) >= MAX_DEPTH:
                    raise _Refused(
                        f"nested more than {MAX_DEPTH} levels deep at {_at(event.start_mark)}; "
                        f"a {kind} file is a few levels deep"
                    )
                if event.anchor is not None:
                    _anchor(anchors, event, _IN_PROGRESS)
                stack.append(_Open({} if is_map else [], is_map, event.anchor, event.start_mark))
                if expanded > MAX_NODES:
                    raise _Refused(_too_big(kind))
                continue
            elif cls is SequenceEndEvent or cls is MappingEndEvent:
                frame = stack.pop()
                value, size, height = frame.value, frame.size, frame.height
                is_scalar = False
                if frame.anchor is not None:
                    anchors[frame.anchor] = (value, size, height, False)
            elif cls is AliasEvent:
                known = anchors.get(str(event.anchor))
                if known is None:
                    raise _Refused(f"undefined alias *{str(event.anchor)[:60]} at {_at(event.start_mark)}")
                if known is _IN_PROGRESS:
                    raise _Refused(
                        f"alias *{str(event.anchor)[:60]} at {_at(event.start_mark)} refers to a node that "
                        "contains it (a recursive structure)"
                    )
                value, size, height, is_scalar = known
                expanded += size
                if len(stack) + height > MAX_DEPTH:
                    raise _Refused(
                        f"alias *{str(event.anchor)[:60]} at {_at(event.start_mark)} nests the document more "
                        f"than {MAX_DEPTH} levels deep; a {kind} file is a few levels deep"
                    )
            else:  # the parser guarantees node events here
                raise _Refused(f"unexpected {cls.__name__} at {_at(event.start_mark)}")
            if expanded > MAX_NODES:
                raise _Refused(_too_big(kind))
            if not stack:
                root = value
                break
            parent = stack[-1]
            parent.size += size
            if height >= parent.height:
                parent.height = height + 1
            if not parent.is_map:
                parent.value.append(value)
            elif parent.has_key:
                parent.value[parent.key] = value
                parent.has_key = False
            else:
                if not is_scalar:
                    mark = frame.mark if cls is not AliasEvent else event.start_mark
                    raise _Refused(
                        f"a {'list' if isinstance(value, list) else 'mapping'} as a mapping key at "
                        f"{_at(mark)}; keys are plain names"
                    )
                if value in parent.value:
                    raise _Refused(
                        f"duplicate key {brief(value, 80)} (each name may appear once) at {_at(event.start_mark)}"
                    )
                parent.key, parent.has_key = value, True
        end = parser.get_event()
        assert isinstance(end, DocumentEndEvent), end
        if not parser.check_event(StreamEndEvent):
            extra = parser.get_event()
            raise _Refused(f"a second document (---) at {_at(extra.start_mark)}; a {kind} file holds one document")
        return root
    except yaml.MarkedYAMLError as exc:
        if "maximum nesting depth" in str(exc.problem):  # libyaml's own limit (1,000), met while scanning ahead
            raise _Refused(
                f"nested more than {MAX_DEPTH} levels deep at {_at(exc.problem_mark)}; a {kind} file is a few levels "
                "deep"
            ) from None
        raise _Syntax(_one_line(exc)) from None
    except yaml.YAMLError as exc:  # a reader error without marks
        raise _Syntax(" ".join(str(exc).split())[: 2 * SHOWN_CHARS]) from None
    finally:
        dispose = getattr(parser, "dispose", None)
        if dispose is not None:
            dispose()


def _anchor(anchors: dict[str, Any], event: Any, entry: object) -> None:
    if event.anchor in anchors:
        raise _Refused(f"duplicate anchor &{str(event.anchor)[:60]} at {_at(event.start_mark)}")
    anchors[event.anchor] = entry


def _too_big(kind: str) -> str:
    return f"the document expands (with its aliases) to more than {MAX_NODES:,} nodes; a {kind} file has a few hundred"


def _one_line(exc: yaml.MarkedYAMLError) -> str:
    """The parser's message on one line: what, where, and what it was reading."""
    problem = " ".join(str(exc.problem or "error").split())
    text = f"{problem} at {_at(exc.problem_mark)}"
    if exc.context:
        context = " ".join(str(exc.context).split())
        text += f" ({context}" + (f" from {_at(exc.context_mark)})" if exc.context_mark is not None else ")")
    return text if len(text) <= 2 * SHOWN_CHARS else text[: 2 * SHOWN_CHARS - 3] + "..."


# -- sources -----------------------------------------------------------------------------------------------------


def _read_file(path: Path, kind: str, builtins: tuple[str, ...], error: type[FileFormatError]) -> str:
    source = str(path)
    try:
        is_file = path.is_file()
        exists = is_file or path.exists()
    except (OSError, ValueError):  # a name the system cannot even look up (too long, a NUL byte)
        is_file = exists = False
    if not is_file:
        if exists:
            what = "a directory" if path.is_dir() else "not a regular file"
            raise error(source, "(file)", f"is {what}, not a {kind} file; give the path of a {kind} file")
        raise error(
            source, "(file)", f"no such {kind} file; give a path or one of the built-in {kind}s: {', '.join(builtins)}"
        )
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise error(source, "(file)", _too_large(size, kind))
        with path.open("rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)  # a file that grows, or reports no size (/proc), stops here
    except OSError as exc:
        raise error(source, "(file)", f"cannot be read: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise error(source, "(file)", _too_large(len(data), kind, at_least=True))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(source, "(file)", f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def _too_large(size: int, kind: str, at_least: bool = False) -> str:
    return (
        f"{'more than ' if at_least else ''}{size:,} bytes, more than the limit of {MAX_FILE_BYTES:,} bytes "
        f"({MAX_FILE_BYTES // 2**20} MiB); a {kind} file has a few kB"
    )


def read_yaml(
    name_or_path: str | Path, package: str, builtins: tuple[str, ...], kind: str, error: type[FileFormatError]
) -> tuple[object, str]:
    """The parsed document and its source name: ``builtin/<name>.yaml`` of ``package`` or the file at a path.

    Raises ``error`` (field ``(file)`` or ``(yaml)``) for a file that is missing, too large, not UTF-8 text or
    not a document within the reader's limits (see the module docstring).
    """
    key = str(name_or_path)
    if key in builtins:
        source = f"<builtin:{key}>"
        text = resources.files(package).joinpath("builtin", f"{key}.yaml").read_text(encoding="utf-8")
    else:
        path = Path(name_or_path)
        source = str(path)
        text = _read_file(path, kind, builtins, error)
    try:
        return _read_document(text, kind), source
    except _Refused as exc:
        raise error(source, "(yaml)", f"not valid YAML: {exc}" if isinstance(exc, _Syntax) else str(exc)) from None
    except RecursionError:  # not expected (the reader is iterative), but never a traceback
        raise error(source, "(yaml)", f"nested too deeply to read; a {kind} file is a few levels deep") from None
    except MemoryError:
        raise error(source, "(yaml)", f"too large to read; a {kind} file has a few kB") from None


# -- one message from pydantic's errors, shared by the task and scene loaders ---------------------------------------

#: ``model_at(loc)``: the schema model holding the field at ``loc`` (to list its allowed fields).
ModelAt = Callable[[tuple[int | str, ...]], Any]


def given(value: Any) -> str:
    """A given value for a message: briefly, with its type where a string or bool stands for something else."""
    return f"{brief(value)}, a {type(value).__name__}" if isinstance(value, bool | str) else brief(value)


def field_problem(err: Any, loc: tuple[int | str, ...], is_key: bool, model_at: ModelAt) -> str | None:
    """The message for the kinds of pydantic error every document shares (an unknown or missing field, a key that
    is not a string, a mapping expected), or None for the caller's own kinds."""
    last = brief(str(loc[-1]), 60) if loc else ""
    if is_key:
        return f"a name (key) must be a string, got {brief(err.get('input'))}"
    if err["type"] == "extra_forbidden":
        return f"unknown field {last}; allowed fields: {', '.join(model_at(loc).model_fields)}"
    if err["type"] == "missing":
        return f"required field {last} is missing; allowed fields: {', '.join(model_at(loc).model_fields)}"
    if err["type"] == "model_type":
        fields = ", ".join(model_at((*loc, "")).model_fields)
        return f"expected a mapping of fields ({fields}), got {given(err.get('input'))}"
    if err["type"] == "dict_type":
        return f"expected a mapping of names to entries, got {given(err.get('input'))}"
    return None


def generic_problem(err: Any) -> str:
    """pydantic's own message, with the value given."""
    return f"{err['msg']} (given: {given(err.get('input'))})"


def with_more(message: str, n_errors: int) -> str:
    """``message`` and how many more problems the document has."""
    more = n_errors - 1
    return message + (f" (and {more} more problem{'s' * (more > 1)})" if more else "")

"""Reading the project's YAML files (workmate.yamlfile): built-ins by name, paths, safe loading, duplicate keys,
the limits for untrusted files (size, control characters, aliases, depth, keys, integers, tags), and error
messages that name the file, the field and the position on one short line."""

from __future__ import annotations

import os
import time
from importlib import resources
from pathlib import Path

import pytest
import yaml

from workmate import yamlfile
from workmate.errors import FileFormatError, SceneFileError, TaskFileError, WorkmateError
from workmate.scene import load_scene
from workmate.task import BUILTIN_TASKS, load_task
from workmate.yamlfile import MAX_DEPTH, MAX_FILE_BYTES, MAX_INT_DIGITS, MAX_NODES, brief, name_list, read_yaml


class ThingFileError(FileFormatError):
    """A caller's own error class: read_yaml raises what it is given."""


BUILTIN_FILES = (
    ("workmate.task", "desktop_assembly"),
    ("workmate.task", "card_task"),
    ("workmate.scene", "desktop_cell"),
)


def _read(path: Path | str) -> object:
    data, _ = read_yaml(path, "workmate.task", BUILTIN_TASKS, "thing", ThingFileError)
    return data


def _write(tmp_path: Path, text: str, name: str = "doc.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _error(path: Path) -> ThingFileError:
    with pytest.raises(ThingFileError) as info:
        _read(path)
    err = info.value
    assert err.source == str(path) and str(err).startswith(f"{path}: {err.field}: ")
    assert isinstance(err, WorkmateError) and isinstance(err, ValueError)
    assert "\n" not in str(err) and len(err.detail) < 450, str(err)[:1000]  # one short line
    return err


def _text_error(tmp_path: Path, text: str) -> str:
    err = _error(_write(tmp_path, text))
    assert err.field == "(yaml)"
    return err.detail


@pytest.fixture(params=[True, False], ids=["libyaml", "pure-python"])
def parser(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> bool:
    """Both event sources: libyaml's parser (when PyYAML has it) and PyYAML's own."""
    if request.param and not yaml.__with_libyaml__:
        pytest.skip("PyYAML was built without libyaml")
    monkeypatch.setattr(yaml, "__with_libyaml__", request.param)
    return bool(request.param)


# -- sources ----------------------------------------------------------------------------------------------------


def test_a_builtin_by_name_is_the_packaged_file() -> None:
    data, source = read_yaml("desktop_assembly", "workmate.task", BUILTIN_TASKS, "task", TaskFileError)
    assert source == "<builtin:desktop_assembly>"
    here = Path(__file__).resolve().parents[1] / "src" / "workmate" / "task" / "builtin" / "desktop_assembly.yaml"
    if here.is_file():  # an editable install: the same text as the source tree's
        assert data == yaml.safe_load(here.read_text(encoding="utf-8"))
    assert isinstance(data, dict) and data["name"] == "desktop_assembly"


@pytest.mark.usefixtures("parser")
def test_the_builtin_files_read_as_safe_load_reads_them() -> None:
    for package, name in BUILTIN_FILES:
        text = resources.files(package).joinpath("builtin", f"{name}.yaml").read_text(encoding="utf-8")
        ours, _ = read_yaml(name, package, (name,), "thing", ThingFileError)
        assert ours == yaml.safe_load(text), name


@pytest.mark.usefixtures("parser")
@pytest.mark.parametrize(
    "text",
    [
        "name: café\nitems: [1, 2.5, true, null, ~, '', 0x1f, 1_000, .inf, -.inf, 2001-12-14]\n",
        "---\na: 1\n...\n",
        "\ufeffa: 1\n",  # a byte-order mark
        "a: !!str 1\nb: !!float 1\nc: !!binary aGVsbG8=\nd: !!int '7'\n",
        "a:\n  - b\n  -\n    c: d\n  - [e, {f: g}]\n",
        "x: &s [1, 2]\ny: *s\nz: &t text\nw: *t\n",
        'q: "tab\\there"\nr: |\n  two\n  lines\n',
        "1: one\n2.5: two\nnull: three\n",
    ],
)
def test_valid_documents_read_as_safe_load_reads_them(tmp_path: Path, text: str) -> None:
    assert _read(_write(tmp_path, text)) == yaml.safe_load(text)


def test_a_path_is_read_as_utf8_and_named_by_its_path(tmp_path: Path) -> None:
    path = _write(tmp_path, "name: café\nitems: [1, 2.5, true, null]\n")
    data, source = read_yaml(path, "workmate.task", BUILTIN_TASKS, "thing", ThingFileError)
    assert source == str(path)
    assert data == {"name": "café", "items": [1, 2.5, True, None]}
    assert _read(str(path)) == data  # a str path too


def test_an_empty_document_is_none(tmp_path: Path) -> None:
    assert _read(_write(tmp_path, "")) is None
    assert _read(_write(tmp_path, "# only a comment\n")) is None


# -- file errors ------------------------------------------------------------------------------------------------


def test_a_missing_file_names_the_builtins(tmp_path: Path) -> None:
    err = _error(tmp_path / "absent.yaml")
    assert err.field == "(file)"
    assert err.detail == "no such thing file; give a path or one of the built-in things: desktop_assembly, card_task"


def test_a_directory_or_a_pipe_is_no_file(tmp_path: Path) -> None:
    err = _error(tmp_path)
    assert err.field == "(file)" and err.detail.startswith("is a directory, not a thing file")
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    start = time.perf_counter()
    err = _error(fifo)  # refused without opening it (opening a pipe would wait for a writer)
    assert time.perf_counter() - start < 1.0
    assert err.detail.startswith("is not a regular file")


def test_a_name_the_system_cannot_look_up(tmp_path: Path) -> None:
    assert _error(Path(str(tmp_path / "a") + "\x00b")).field == "(file)"
    assert "no such thing file" in _error(tmp_path / ("x" * 5000)).detail


def test_a_file_that_is_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: café\n".encode("latin-1"))
    err = _error(path)
    assert err.field == "(file)" and "not UTF-8 text (invalid continuation byte at byte 9)" in err.detail


@pytest.mark.parametrize("size", [MAX_FILE_BYTES + 1, 10 * 2**20])
def test_a_file_past_the_size_limit_is_refused_before_it_is_read(tmp_path: Path, size: int) -> None:
    path = tmp_path / "big.yaml"
    with path.open("wb") as f:  # valid YAML all the way: only its size is wrong
        line = b"- item\n"
        f.write(line * (size // len(line) + 1))
    start = time.perf_counter()
    err = _error(path)
    assert time.perf_counter() - start < 0.5
    assert err.field == "(file)"
    assert f"more than the limit of {MAX_FILE_BYTES:,} bytes (2 MiB)" in err.detail
    assert f"{path.stat().st_size:,} bytes" in err.detail


def test_a_file_at_the_size_limit_is_read(tmp_path: Path) -> None:
    body = "- item\n" * 1000
    text = "# " + "x" * (MAX_FILE_BYTES - len(body) - 3) + "\n" + body
    assert len(text.encode()) == MAX_FILE_BYTES
    assert _read(_write(tmp_path, text)) == ["item"] * 1000


# -- syntax errors: one line, with the position -----------------------------------------------------------------


@pytest.mark.usefixtures("parser")
@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("name: ok\nlist: [1, 2\nother: 3\n", "line 3, column 6"),
        ("a: b: c\n", "line 1, column 5"),
        ("a:\n  - b\n c: d\n", "line 3, column 2"),
        ('a: "unclosed\n', "line 2, column 1"),
        ("a: *undefined\n", "line 1, column 4"),
    ],
)
def test_invalid_yaml_names_the_line_and_column_on_one_line(tmp_path: Path, text: str, where: str) -> None:
    detail = _text_error(tmp_path, text)
    assert detail.startswith("not valid YAML: ") or "undefined alias" in detail
    assert where in detail


def test_a_second_document_is_refused(tmp_path: Path) -> None:
    detail = _text_error(tmp_path, "a: 1\n---\nb: 2\n")
    assert detail == "a second document (---) at line 2, column 1; a thing file holds one document"


# -- duplicate and complex keys ---------------------------------------------------------------------------------


@pytest.mark.usefixtures("parser")
@pytest.mark.parametrize(
    ("text", "key", "line"),
    [
        ("name: a\nname: b\n", "name", 2),
        ("outer:\n  x: 1\n  y: 2\n  x: 3\n", "x", 4),  # nested
        ("- {a: 1, a: 2}\n", "a", 1),  # flow style, in a list
        ("1: a\n1: b\n", 1, 2),  # a non-string key
        ("k: &k a\na: 1\n*k : 2\n", "a", 3),  # through an alias
    ],
)
def test_duplicate_keys_are_rejected_where_they_are(tmp_path: Path, text: str, key: object, line: int) -> None:
    """Plain YAML keeps the last value silently; the loader rejects the file and points at the second key."""
    assert isinstance(yaml.safe_load(text), dict | list)  # plain YAML takes it
    detail = _text_error(tmp_path, text)
    assert f"duplicate key {key!r} (each name may appear once) at line {line}," in detail


def test_the_same_key_in_different_mappings_is_fine(tmp_path: Path) -> None:
    text = "a: {name: 1}\nb: {name: 2}\n"
    assert _read(_write(tmp_path, text)) == {"a": {"name": 1}, "b": {"name": 2}}


@pytest.mark.usefixtures("parser")
@pytest.mark.parametrize(
    ("text", "what"),
    [
        ("? [a]\n: b\n", "a list as a mapping key at line 1"),
        ("? {a: 1}\n: b\n", "a mapping as a mapping key at line 1"),
        ("{[a, b]: c}\n", "a list as a mapping key at line 1"),
        ("x: &l [a]\n*l : b\n", "a list as a mapping key at line 2"),
    ],
)
def test_a_list_or_mapping_as_a_key_is_refused(tmp_path: Path, text: str, what: str) -> None:
    detail = _text_error(tmp_path, text)
    assert detail.startswith(what) and detail.endswith("; keys are plain names")


def test_merge_keys_are_refused(tmp_path: Path) -> None:
    detail = _text_error(tmp_path, "a: &a {x: 1}\nb: {<<: *a, y: 2}\n")
    assert detail.startswith("merge keys (<<) are not supported (line 2, column 5)")


# -- values: tags, integers, control characters -----------------------------------------------------------------


def test_python_tags_are_not_constructed(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    detail = _text_error(tmp_path, f"name: !!python/object/apply:os.mkdir [{str(marker)!r}]\n")
    assert detail.startswith("unsupported tag '!!python/object/apply:os.mkdir' on a list at line 1, column 7")
    assert not marker.exists()  # nothing ran
    assert "python/name:os.system" in _text_error(tmp_path, "x: !!python/name:os.system\n")


@pytest.mark.usefixtures("parser")
@pytest.mark.parametrize(
    ("text", "detail"),
    [
        ("n: !!int foo\n", "'foo' at line 1, column 4 is not a valid int"),
        ("n: !!float foo\n", "'foo' at line 1, column 4 is not a valid float"),
        ("n: !!bool foo\n", "'foo' at line 1, column 4 is not a valid bool"),
        ("n: !!timestamp foo\n", "'foo' at line 1, column 4 is not a valid timestamp"),
        ("n: !!map [a]\n", "unsupported tag '!!map' on a list at line 1, column 4"),
        ("n: !!set {a: null}\n", "unsupported tag '!!set' on a mapping at line 1, column 4"),
        ("n: !!omap [{a: 1}]\n", "unsupported tag '!!omap' on a list at line 1, column 4"),
        ("n: !custom x\n", "unsupported tag '!custom' on a value at line 1, column 4"),
    ],
)
def test_explicit_tags_that_do_not_fit_are_refused(tmp_path: Path, text: str, detail: str) -> None:
    assert _text_error(tmp_path, text).startswith(detail)


def test_integers_are_limited_in_digits(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="4300"):  # what plain YAML does with a long integer
        yaml.safe_load("n: " + "9" * 5000)
    detail = _text_error(tmp_path, "n: " + "9" * 5000 + "\n")
    assert detail == f"an integer of 5,000 digits at line 1, column 4; at most {MAX_INT_DIGITS} digits allowed"
    assert _read(_write(tmp_path, "n: " + "9" * MAX_INT_DIGITS + "\n")) == {"n": int("9" * MAX_INT_DIGITS)}
    assert "31 digits" in _text_error(tmp_path, "n: -" + "1_" * 30 + "1\n")


@pytest.mark.usefixtures("parser")
@pytest.mark.parametrize(
    ("text", "code", "where"),
    [
        ("name: a\x00b\n", "U+0000 (NUL)", "line 1, column 8"),
        ("a: 1\nname: \x1b[31mred\n", "U+001B", "line 2, column 7"),
        ("a: 1\x7f\n", "U+007F", "line 1, column 5"),
        ("a: 1\nb: x\x85y\n", "U+0085", "line 2, column 5"),  # NEL: a C1 control character, though YAML takes it
        ('name: "a\\0b"\n', "U+0000", "line 1, column 7"),  # written as an escape
        ('name: "bell\\a"\n', "U+0007", "line 1, column 7"),
    ],
)
def test_control_characters_are_refused_with_their_position(tmp_path: Path, text: str, code: str, where: str) -> None:
    detail = _text_error(tmp_path, text)
    assert f"control character {code}" in detail and where in detail
    assert "tabs and newlines are the only control characters allowed" in detail


def test_tabs_and_newlines_are_text(tmp_path: Path) -> None:
    assert _read(_write(tmp_path, 'a: "x\\ty"\nb: |\n  one\n  two\nc:\tz\n')) == {
        "a": "x\ty",
        "b": "one\ntwo\n",
        "c": "z",
    }


# -- aliases and depth ------------------------------------------------------------------------------------------


def _laughs(levels: int, width: int = 10) -> str:
    """The "billion laughs" document: each level a list of ``width`` aliases of the level below."""
    lines = ["l0: &l0 [" + ", ".join(["lol"] * width) + "]"]
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "\n".join(lines) + f"\nname: *l{levels - 1}\n"


@pytest.mark.usefixtures("parser")
def test_a_billion_laughs_is_rejected_before_it_is_built(tmp_path: Path) -> None:
    path = _write(tmp_path, _laughs(9))  # 10^9 strings once expanded, from 9 lines
    start = time.perf_counter()
    err = _error(path)
    assert time.perf_counter() - start < 1.0
    assert err.field == "(yaml)"
    assert (
        err.detail
        == f"the document expands (with its aliases) to more than {MAX_NODES:,} nodes; a thing file has a few hundred"
    )
    # through the loaders: the file's own error class, no giant message
    for load, cls in ((load_task, TaskFileError), (load_scene, SceneFileError)):
        with pytest.raises(cls, match="expands .* to more than") as info:
            load(path)
        assert len(str(info.value)) < 300


def test_an_alias_bomb_just_under_the_limit_gives_a_short_message(tmp_path: Path) -> None:
    """Expanded to just under MAX_NODES, a wrong-typed `name` is refused by the task's schema: the message shows
    the start of the value, not its 10^5 strings."""
    levels = ["&l0 [" + ", ".join(["lol"] * 10) + "]"]
    levels += [f"&l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]" for i in range(1, 5)]
    path = _write(tmp_path, f"name: [{', '.join(levels)}]\n")  # 111,110 strings once expanded
    start = time.perf_counter()
    with pytest.raises(TaskFileError) as info:
        load_task(path)
    assert time.perf_counter() - start < 1.0
    assert info.value.field == "name" and len(str(info.value)) < 450, str(info.value)[:1000]
    assert "given: [['lol', 'lol'" in str(info.value)


def test_a_few_aliases_are_fine(tmp_path: Path) -> None:
    data = _read(_write(tmp_path, _laughs(3)))  # 10^3 strings: small enough
    assert isinstance(data, dict) and len(data["name"]) == 10 and data["name"][0][0] == ["lol"] * 10


@pytest.mark.usefixtures("parser")
@pytest.mark.parametrize(
    ("text", "size"),
    [
        ("a", 1),
        ("[a, b]", 3),
        ("{a: 1}", 3),
        ("x: &s [1, 2]\ny: *s\n", 9),  # the aliased list counts at each use: 1 + (1 + 3) + (1 + 3)
        ("x: &s [1, &t [2, 3]]\ny: [*s, *t]\n", 17),  # 1 + (1 + 5) + (1 + (1 + 5 + 3))
    ],
)
def test_the_expanded_size_is_counted_alias_by_alias(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, text: str, size: int
) -> None:
    """A document of exactly MAX_NODES expanded nodes is read; with the limit one lower it is refused."""
    path = _write(tmp_path, text)
    monkeypatch.setattr(yamlfile, "MAX_NODES", size)
    _read(path)
    monkeypatch.setattr(yamlfile, "MAX_NODES", size - 1)
    assert "expands (with its aliases) to more than" in _error(path).detail


def test_a_recursive_alias_is_refused(tmp_path: Path) -> None:
    assert isinstance(yaml.safe_load("&s [*s]"), list)  # plain YAML builds a list inside itself
    detail = _text_error(tmp_path, "a: &s [1, *s]\n")
    assert detail == "alias *s at line 1, column 11 refers to a node that contains it (a recursive structure)"
    assert "recursive" in _text_error(tmp_path, "a: &m {k: *m}\n")


@pytest.mark.usefixtures("parser")
def test_a_document_nested_too_deeply_is_rejected(tmp_path: Path) -> None:
    start = time.perf_counter()
    detail = _text_error(tmp_path, "[" * 50_000 + "]" * 50_000)
    assert time.perf_counter() - start < 1.0
    assert detail.startswith(f"nested more than {MAX_DEPTH} levels deep at line 1, column ")
    assert detail.endswith("; a thing file is a few levels deep")
    deepest = "[" * MAX_DEPTH + "]" * MAX_DEPTH
    assert _read(_write(tmp_path, deepest)) == yaml.safe_load(deepest)
    assert "nested more than" in _text_error(tmp_path, "[" + deepest + "]")
    block = "".join("  " * i + f"k{i}:\n" for i in range(MAX_DEPTH + 1)) + "  " * (MAX_DEPTH + 1) + "leaf\n"
    assert "nested more than" in _text_error(tmp_path, block)


def test_depth_counts_through_aliases(tmp_path: Path) -> None:
    """Each alias one level deeper than its anchor: small in nodes, deep once expanded."""
    levels = MAX_DEPTH + 5
    lines = ["a0: &a0 [x]"] + [f"a{i}: &a{i} [*a{i - 1}]" for i in range(1, levels)]
    detail = _text_error(tmp_path, "\n".join(lines) + "\n")
    assert f"nests the document more than {MAX_DEPTH} levels deep" in detail


def test_the_builtin_files_are_far_below_the_limits(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(yamlfile, "MAX_NODES", MAX_NODES // 100)
    monkeypatch.setattr(yamlfile, "MAX_DEPTH", 6)
    for package, name in BUILTIN_FILES:
        read_yaml(name, package, (name,), "thing", ThingFileError)  # no error
        size = len(resources.files(package).joinpath("builtin", f"{name}.yaml").read_bytes())
        assert size < MAX_FILE_BYTES // 100, name


# -- short messages ---------------------------------------------------------------------------------------------


def test_brief_is_short_whatever_it_is_given() -> None:
    deep: list[object] = []
    for _ in range(100_000):
        deep = [deep]
    wide = [["x" * 10_000] * 1000] * 1000  # a million strings (shared, as an alias bomb shares them)
    for value in (deep, wide, "y" * 100_000, 10**10_000, {i: i for i in range(10_000)}):
        start = time.perf_counter()
        text = brief(value)
        assert time.perf_counter() - start < 0.1
        assert 0 < len(text) <= 200
    assert brief(10**10_000) == "<an integer of over 1,200 digits>"
    assert brief(10**200) == "<an integer of 201 digits>"
    assert brief("name") == "'name'" and brief([1, 2]) == "[1, 2]" and brief(2.5) == "2.5"
    assert brief("z" * 300, 50).endswith("...") and len(brief("z" * 300, 50)) == 50


def test_name_list_shows_a_few_names() -> None:
    assert name_list([]) == "(none declared)"
    assert name_list(["b", "a"]) == "a, b" and name_list(["b", "a"], sort=False) == "b, a"
    many = name_list(f"n{i:05d}" for i in range(10_000))
    assert many.startswith("n00000, n00001") and many.endswith(", and 9,980 more") and len(many) < 300
    assert len(name_list(["q" * 1000])) == 60

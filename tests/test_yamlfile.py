"""Reading the project's YAML files (workmate.yamlfile): built-ins by name, paths, safe loading, duplicate keys,
oversized and overdeep documents, and error messages that name the file, the field and the position."""

from __future__ import annotations

import time
from importlib import resources
from pathlib import Path

import pytest
import yaml

from workmate.errors import FileFormatError, SceneFileError, TaskFileError, WorkmateError
from workmate.scene import load_scene
from workmate.task import BUILTIN_TASKS, load_task
from workmate.yamlfile import MAX_NODES, _UniqueKeyLoader, expanded_size, read_yaml


class ThingFileError(FileFormatError):
    """A caller's own error class: read_yaml raises what it is given."""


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
    return err


# -- sources ----------------------------------------------------------------------------------------------------


def test_a_builtin_by_name_is_the_packaged_file() -> None:
    data, source = read_yaml("desktop_assembly", "workmate.task", BUILTIN_TASKS, "task", TaskFileError)
    assert source == "<builtin:desktop_assembly>"
    here = Path(__file__).resolve().parents[1] / "src" / "workmate" / "task" / "builtin" / "desktop_assembly.yaml"
    if here.is_file():  # an editable install: the same text as the source tree's
        assert data == yaml.safe_load(here.read_text(encoding="utf-8"))
    assert isinstance(data, dict) and data["name"] == "desktop_assembly"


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
    assert _error(tmp_path).field == "(file)"  # a directory is no file either


def test_a_file_that_is_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: café\n".encode("latin-1"))
    err = _error(path)
    assert err.field == "(file)" and "not UTF-8 text (invalid continuation byte at byte 9)" in err.detail


def test_invalid_yaml_names_the_file_line_and_column(tmp_path: Path) -> None:
    path = _write(tmp_path, "name: ok\nlist: [1, 2\nother: 3\n")
    err = _error(path)
    assert err.field == "(yaml)" and err.detail.startswith("not valid YAML: ")
    assert f'in "{path}", line 3' in err.detail  # the mark names the file, not "<unicode string>"


# -- duplicate keys ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "key", "line"),
    [
        ("name: a\nname: b\n", "name", 2),
        ("outer:\n  x: 1\n  y: 2\n  x: 3\n", "x", 4),  # nested
        ("- {a: 1, a: 2}\n", "a", 1),  # flow style, in a list
        ("1: a\n1: b\n", 1, 2),  # a non-string key
    ],
)
def test_duplicate_keys_are_rejected_where_they_are(tmp_path: Path, text: str, key: object, line: int) -> None:
    """Plain YAML keeps the last value silently; the loader rejects the file and points at the second key."""
    assert isinstance(yaml.safe_load(text), dict | list)  # plain YAML takes it
    err = _error(_write(tmp_path, text))
    assert err.field == "(yaml)"
    assert f"duplicate key {key!r} (each name may appear once)" in err.detail
    assert f"line {line}," in err.detail


def test_the_same_key_in_different_mappings_is_fine(tmp_path: Path) -> None:
    text = "a: {name: 1}\nb: {name: 2}\n"
    assert _read(_write(tmp_path, text)) == {"a": {"name": 1}, "b": {"name": 2}}


# -- untrusted input --------------------------------------------------------------------------------------------


def test_python_tags_are_not_constructed(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    text = f"name: !!python/object/apply:os.mkdir [{str(marker)!r}]\n"
    err = _error(_write(tmp_path, text))
    assert err.field == "(yaml)" and "could not determine a constructor" in err.detail
    assert not marker.exists()  # nothing ran
    err = _error(_write(tmp_path, "x: !!python/name:os.system\n"))
    assert "python/name:os.system" in err.detail


def _laughs(levels: int, width: int = 10) -> str:
    """The "billion laughs" document: each level a list of ``width`` aliases of the level below."""
    lines = ["l0: &l0 [" + ", ".join(["lol"] * width) + "]"]
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "\n".join(lines) + f"\nname: *l{levels - 1}\n"


def test_a_billion_laughs_is_rejected_before_it_is_built(tmp_path: Path) -> None:
    path = _write(tmp_path, _laughs(9))  # 10^9 strings once expanded, from 9 lines
    start = time.perf_counter()
    err = _error(path)
    assert time.perf_counter() - start < 5.0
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


def test_a_few_aliases_are_fine(tmp_path: Path) -> None:
    data = _read(_write(tmp_path, _laughs(3)))  # 10^3 strings: small enough
    assert isinstance(data, dict) and len(data["name"]) == 10 and data["name"][0][0] == ["lol"] * 10


def test_a_document_nested_too_deeply_is_rejected(tmp_path: Path) -> None:
    err = _error(_write(tmp_path, "[" * 50_000 + "]" * 50_000))
    assert err.field == "(yaml)" and err.detail == "nested too deeply to read; a thing file is a few levels deep"
    assert _read(_write(tmp_path, "[" * 20 + "]" * 20)) == [[[[[[[[[[[[[[[[[[[[]]]]]]]]]]]]]]]]]]]]


@pytest.mark.parametrize(
    ("text", "size"),
    [
        ("a", 1),
        ("[a, b]", 3),
        ("{a: 1}", 3),
        ("x: &s [1, 2]\ny: *s\n", 9),  # the aliased list counts at each use: 1 + (1 + 3) + (1 + 3)
        ("&s [*s]", 2),  # a list inside itself counts once
    ],
)
def test_expanded_size_of_hand_counted_documents(text: str, size: int) -> None:
    loader = _UniqueKeyLoader(text)
    try:
        node = loader.get_single_node()
    finally:
        loader.dispose()
    assert node is not None
    assert expanded_size(node) == size
    assert expanded_size(node, limit=size - 1) == size  # past the limit: limit + 1


def test_the_builtin_files_are_far_below_the_limit() -> None:
    for package, name in (
        ("workmate.task", "desktop_assembly"),
        ("workmate.task", "card_task"),
        ("workmate.scene", "desktop_cell"),
    ):
        text = resources.files(package).joinpath("builtin", f"{name}.yaml").read_text(encoding="utf-8")
        loader = _UniqueKeyLoader(text)
        try:
            node = loader.get_single_node()
        finally:
            loader.dispose()
        assert 50 < expanded_size(node) < MAX_NODES // 100, name

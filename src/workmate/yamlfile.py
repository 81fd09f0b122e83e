"""Reading the project's YAML files (tasks, scenes): built-in by name or a path, untrusted input throughout.

Parsing is ``yaml.safe_load``'s, plus a check for duplicate mapping keys (which plain YAML silently drops: the
last one would win); problems raise the caller's :class:`~workmate.errors.FileFormatError` subclass naming the
file, with YAML's line and column. Two more guards for untrusted files: a document whose aliases would expand it
past :data:`MAX_NODES` nodes ("billion laughs": a few lines that become gigabytes once an error message or a
validator walks them) is rejected before it is built, and so is one nested too deeply for Python's recursion.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from workmate.errors import FileFormatError

#: Largest document accepted, in YAML nodes (scalars, sequences, mappings) with every alias expanded. The built-in
#: task and scene files have a few hundred.
MAX_NODES = 100_000


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate mapping keys instead of keeping the last one."""


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (each name may appear once)", key_node.start_mark
            )
        seen.add(key)
    return dict(loader.construct_mapping(node, deep=deep))


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def expanded_size(root: yaml.Node, limit: int = MAX_NODES) -> int:
    """Number of nodes of the document under ``root`` with every alias expanded, counted up to just past ``limit``.

    An alias is the same node object as its anchor, so a shared subtree counts once per use; a recursive alias
    (a node inside itself) counts once. Iterative: the depth of the document does not matter.
    """
    size: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if children_done:
            on_path.discard(key)
            total = 1
            for child in _children(node):
                total += size.get(id(child), 1)  # 1: a recursive alias back to a node on the path
                if total > limit:
                    break
            size[key] = min(total, limit + 1)
            if total > limit:
                return limit + 1
            continue
        if key in size or key in on_path:
            continue
        on_path.add(key)
        stack.append((node, True))
        stack.extend((child, False) for child in _children(node) if id(child) not in size)
    return size[id(root)]


def read_yaml(
    name_or_path: str | Path, package: str, builtins: tuple[str, ...], kind: str, error: type[FileFormatError]
) -> tuple[object, str]:
    """The parsed document and its source name: ``builtin/<name>.yaml`` of ``package`` or the file at a path."""
    key = str(name_or_path)
    if key in builtins:
        source = f"<builtin:{key}>"
        text = resources.files(package).joinpath("builtin", f"{key}.yaml").read_text(encoding="utf-8")
    else:
        path = Path(name_or_path)
        source = str(path)
        if not path.is_file():
            raise error(
                source,
                "(file)",
                f"no such {kind} file; give a path or one of the built-in {kind}s: {', '.join(builtins)}",
            )
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise error(source, "(file)", f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
        except OSError as exc:
            raise error(source, "(file)", f"cannot be read: {exc.strerror or exc}") from None
    loader = _UniqueKeyLoader(text)
    loader.name = source  # error marks name the file, not "<unicode string>"
    try:
        node = loader.get_single_node()
        if node is None:  # an empty document
            return None, source
        if expanded_size(node) > MAX_NODES:
            raise error(
                source,
                "(yaml)",
                f"the document expands (with its aliases) to more than {MAX_NODES:,} nodes; "
                f"a {kind} file has a few hundred",
            )
        return loader.construct_document(node), source
    except yaml.YAMLError as exc:
        raise error(source, "(yaml)", f"not valid YAML: {exc}") from None
    except RecursionError:
        raise error(source, "(yaml)", f"nested too deeply to read; a {kind} file is a few levels deep") from None
    finally:
        loader.dispose()

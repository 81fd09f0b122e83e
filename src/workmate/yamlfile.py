"""Reading the project's YAML files (tasks, scenes): built-in by name or a path, untrusted input throughout.

Parsing is ``yaml.safe_load``'s, plus a check for duplicate mapping keys (which plain YAML silently drops: the
last one would win); problems raise the caller's :class:`~workmate.errors.FileFormatError` subclass naming the
file, with YAML's line and column.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from workmate.errors import FileFormatError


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
        return loader.get_single_data(), source
    except yaml.YAMLError as exc:
        raise error(source, "(yaml)", f"not valid YAML: {exc}") from None
    finally:
        loader.dispose()

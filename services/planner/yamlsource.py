"""YAML documents that remember the line of every value, so errors can point into the file."""

from __future__ import annotations

from typing import Any, NamedTuple

import yaml

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class Document(NamedTuple):
    """A parsed YAML document.

    Attributes:
        data: Plain Python value (dicts, lists, scalars).
        lines: Path of each value (``hyperarcs[3].children[1]``; ``""`` is the document) ->
            1-based line where it starts.
        duplicate_keys: Paths of mapping keys given more than once (the last one wins in
            ``data``).
    """

    data: Any
    lines: dict[str, int]
    duplicate_keys: tuple[str, ...]


def child_path(path: str, key: object) -> str:
    """The path of ``key`` (a mapping key or a sequence index) inside ``path``."""
    if isinstance(key, int) and not isinstance(key, bool):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def parse_yaml(text: str) -> Document:
    """Parses one YAML document; raises ``yaml.YAMLError`` (with a mark) on bad syntax."""
    loader = _Loader(text)
    try:
        root = loader.get_single_node()
        lines: dict[str, int] = {}
        duplicates: list[str] = []
        data = None if root is None else _convert(loader, root, "", 1, lines, duplicates)
    finally:
        loader.dispose()
    return Document(data, lines, tuple(duplicates))


def _convert(
    loader: Any,
    node: yaml.Node,
    path: str,
    line: int,
    lines: dict[str, int],
    duplicates: list[str],
) -> Any:
    lines[path] = line
    if isinstance(node, yaml.MappingNode):
        mapping: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node, deep=True)
            if not isinstance(key, str | int | float | bool):
                key = str(key)
            key_path = child_path(path, str(key) if isinstance(key, int | float) else key)
            if key in mapping:
                duplicates.append(key_path)
            mapping[key] = _convert(
                loader, value_node, key_path, key_node.start_mark.line + 1, lines, duplicates
            )
        return mapping
    if isinstance(node, yaml.SequenceNode):
        return [
            _convert(
                loader, item, child_path(path, index), item.start_mark.line + 1, lines, duplicates
            )
            for index, item in enumerate(node.value)
        ]
    return loader.construct_object(node, deep=True)

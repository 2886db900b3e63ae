"""A strict YAML reader for every config file the project loads (vehicles, links, missions,
sweeps, swarms, controllers, training scenarios).

Plain ``yaml.safe_load`` accepts inputs that a configuration never needs and that turn a typo or
a hostile file into a hang, a memory blow-up or a traceback.  This reader refuses them, each with
one line naming the file, the line and the problem (:class:`YamlError`, a :class:`BadInput`):

- aliases (``*name``): nested aliases expand exponentially ("billion laughs"); anchors alone are
  harmless but useless without aliases, so both are refused;
- nesting deeper than :data:`MAX_DEPTH` and documents larger than :data:`MAX_BYTES`;
- duplicate keys in a mapping (YAML 1.2 forbids them; PyYAML keeps the last silently);
- bytes that are not UTF-8;
- non-finite numbers (``.inf``, ``.nan``) and integers beyond 64 bits, unless the caller asks
  for them.

It returns the data and a map from each value's path (a tuple of keys and indices) to its line,
so a validation error found later can still name the line.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import yaml

from core.errors import BadInput

#: the deepest nesting a config file may use (the deepest shipped file uses 4)
MAX_DEPTH = 32
#: the largest config file read (the largest shipped YAML is ~3 kB)
MAX_BYTES = 1 << 20
#: documents parsed already, by (text, allow_nonfinite): a flight reads its PID gains and its
#: vehicle twice (~15 ms of pure-Python parsing each time); a hit returns deep copies
_PARSED: dict[tuple[str, bool], tuple[Any, dict[tuple, int]]] = {}
_PARSED_MAX = 64
#: integers a config may hold: signed 64-bit
MAX_ABS_INT = 2**63 - 1


class YamlError(BadInput):
    """A config file that is not the plain YAML a config must be."""

    def __init__(self, source: str, line: int | None, why: str) -> None:
        self.source, self.line, self.why = source, line, why
        where = f"{source}:{line}" if line else source
        super().__init__(f"{where}: {why}")


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses aliases/anchors, deep nesting and duplicate keys."""

    source = "<yaml>"

    def compose_node(self, parent, index):  # noqa: D102 - PyYAML hook
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            raise YamlError(self.source, event.start_mark.line + 1,
                            f"YAML alias *{event.anchor} is not allowed in a config file")
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            raise YamlError(self.source, event.start_mark.line + 1,
                            f"YAML anchor &{anchor} is not allowed in a config file")
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_DEPTH:
                raise YamlError(self.source, event.start_mark.line + 1,
                                f"nested deeper than {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_yaml_int(self, node):  # noqa: D102 - PyYAML hook
        if len(node.value) > 40:  # long before Python's 4300-digit guard or a 64-bit overflow
            raise YamlError(self.source, node.start_mark.line + 1,
                            f"integer {node.value[:24]}… is out of range (beyond 64 bits)")
        return super().construct_yaml_int(node)

    def construct_mapping(self, node, deep=False):  # noqa: D102 - PyYAML hook
        if isinstance(node, yaml.MappingNode):
            seen: set = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # an unhashable key: PyYAML's own error follows
                    continue
                if duplicate:
                    raise YamlError(self.source, key_node.start_mark.line + 1,
                                    f"duplicate key {key!r}")
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _check_numbers(node: yaml.Node, value: Any, source: str, allow_nonfinite: bool) -> None:
    if isinstance(value, bool):
        return
    if isinstance(value, int) and abs(value) > MAX_ABS_INT:
        raise YamlError(source, node.start_mark.line + 1,
                        f"integer {node.value[:24]}{'…' if len(node.value) > 24 else ''} is "
                        "out of range (beyond 64 bits)")
    if isinstance(value, float) and not allow_nonfinite and not math.isfinite(value):
        raise YamlError(source, node.start_mark.line + 1,
                        f"non-finite number {node.value!r} is not allowed")


def _walk(node: yaml.Node, data: Any, path: tuple, lines: dict[tuple, int], source: str,
          allow_nonfinite: bool) -> None:
    """Record the line of every key (a mapping entry's line is its key's) and list item, and
    check every scalar number."""
    lines.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode) and isinstance(data, dict):
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                continue
            key = _scalar(key_node)
            _check_numbers(key_node, key, source, allow_nonfinite)
            if key in data:
                lines[path + (key,)] = key_node.start_mark.line + 1
                _walk(value_node, data[key], path + (key,), lines, source, allow_nonfinite)
    elif isinstance(node, yaml.SequenceNode) and isinstance(data, list):
        for i, (child, value) in enumerate(zip(node.value, data, strict=False)):
            lines[path + (i,)] = child.start_mark.line + 1
            _walk(child, value, path + (i,), lines, source, allow_nonfinite)
    elif isinstance(node, yaml.ScalarNode):
        _check_numbers(node, data, source, allow_nonfinite)


def _scalar(node: yaml.ScalarNode) -> Any:
    return yaml.SafeLoader("").construct_object(node, deep=True)


def parse_yaml(text: str | bytes, source: str = "<yaml>", *,
               allow_nonfinite: bool = False) -> tuple[Any, dict[tuple, int]]:
    """Parse one YAML document strictly; returns ``(data, lines)``.

    ``lines`` maps each value's path (keys and list indices from the root) to its 1-based line.
    Raises :class:`YamlError` naming ``source``, the line and the problem."""
    if isinstance(text, bytes):
        if len(text) > MAX_BYTES:
            raise YamlError(source, None, f"file is larger than {MAX_BYTES} bytes")
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = text[:exc.start].count(b"\n") + 1
            raise YamlError(source, line, f"not UTF-8 (byte {exc.start})") from None
    elif len(text) > MAX_BYTES:
        raise YamlError(source, None, f"file is larger than {MAX_BYTES} bytes")
    text = text.removeprefix("\ufeff")
    hit = _PARSED.get((text, allow_nonfinite))
    if hit is not None:  # a valid document seen before: the same result (source only names errors)
        return copy.deepcopy(hit[0]), dict(hit[1])
    loader = None
    try:
        loader = _StrictLoader(text)
        loader.source = source
        node = loader.get_single_node()
        if node is None:
            return None, {}
        data = loader.construct_document(node)
    except YamlError:
        raise
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        why = (exc.problem or exc.context or "invalid YAML").strip()
        raise YamlError(source, line, f"invalid YAML: {why}") from None
    except yaml.YAMLError as exc:
        raise YamlError(source, None, f"invalid YAML: {str(exc).splitlines()[0]}") from None
    except (ValueError, TypeError, OverflowError) as exc:  # a scalar PyYAML cannot construct
        raise YamlError(source, None, f"invalid YAML value: {str(exc).splitlines()[0]}") from None
    except RecursionError:
        raise YamlError(source, None, "nested too deeply") from None
    finally:
        if loader is not None:
            loader.dispose()
    lines: dict[tuple, int] = {}
    _walk(node, data, (), lines, source, allow_nonfinite)
    if len(_PARSED) >= _PARSED_MAX:
        _PARSED.pop(next(iter(_PARSED)))
    _PARSED[(text, allow_nonfinite)] = (copy.deepcopy(data), dict(lines))
    return data, lines


def read_yaml(path: str | Path, *, allow_nonfinite: bool = False
              ) -> tuple[Any, dict[tuple, int]]:
    """Read and parse a YAML file strictly (see :func:`parse_yaml`); a missing or unreadable
    file is a :class:`YamlError` too."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_BYTES:
            raise YamlError(str(p), None, f"file is larger than {MAX_BYTES} bytes")
        raw = p.read_bytes()
    except FileNotFoundError:
        raise YamlError(str(p), None, "no such file") from None
    except IsADirectoryError:
        raise YamlError(str(p), None, "is a directory, not a file") from None
    except OSError as exc:
        raise YamlError(str(p), None, f"cannot read: {exc.strerror or exc}") from None
    return parse_yaml(raw, str(p), allow_nonfinite=allow_nonfinite)


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _StrictLoader.construct_yaml_int)

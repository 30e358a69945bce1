"""Reading YAML input files strictly and within bounds.

:func:`load_yaml` is PyYAML's safe loader with four additions, each an :class:`InputError`
(exit status 2) naming the file and the line:

- the file must be UTF-8 text (a UTF-8 byte-order mark is accepted) and at most
  ``VICOPT_MAX_YAML_BYTES`` long;
- a key repeated in one mapping is refused (PyYAML keeps the last one silently);
- the document, with every alias expanded, may hold at most ``VICOPT_MAX_YAML_NODES`` nodes and
  nest at most ``VICOPT_MAX_YAML_DEPTH`` levels, so that a small file of nested aliases (an
  "alias bomb") is refused in milliseconds instead of expanding to gigabytes in a validator or
  an error message. The expanded size is counted on the node graph, each shared node once, so
  the count itself costs time proportional to the file.

The limits are :mod:`vicopt.limits`.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Dict

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from .errors import InputError
from .limits import limit


class _Refused(yaml.YAMLError):
    def __init__(self, reason: str, node: Node):
        super().__init__(reason)
        self.reason = reason
        self.problem_mark = node.start_mark


def _expanded_size(root: Node, max_nodes: int, max_depth: int) -> int:
    """Nodes of the document with every alias expanded; raises :class:`_Refused` beyond a limit."""
    memo: Dict[int, int] = {}
    height: Dict[int, int] = {}
    active = set()

    def visit(node: Node, depth: int) -> int:
        key = id(node)
        if key in memo:
            if depth + height[key] > max_depth:
                raise _Refused(f"nests deeper than {max_depth} levels (VICOPT_MAX_YAML_DEPTH)", node)
            return memo[key]
        if key in active:
            raise _Refused("holds a recursive alias", node)
        if depth > max_depth:
            raise _Refused(f"nests deeper than {max_depth} levels (VICOPT_MAX_YAML_DEPTH)", node)
        active.add(key)
        total, h = 1, 0
        if isinstance(node, SequenceNode):
            children = node.value
        elif isinstance(node, MappingNode):
            children = [c for pair in node.value for c in pair]
        else:
            children = []
        for child in children:
            total += visit(child, depth + 1)
            h = max(h, height[id(child)] + 1)
            if total > max_nodes:
                raise _Refused(f"expands to more than {max_nodes:,} nodes with its aliases "
                               "(VICOPT_MAX_YAML_NODES)", node)
        active.discard(key)
        memo[key], height[key] = total, h
        return total

    return visit(root, 0)


class StrictLoader(yaml.SafeLoader):
    """Safe loader refusing duplicate keys and documents beyond the expansion limits.

    Numbers in exponent form without a dot (``1e6``, ``5e-3``) are floats, as in YAML 1.2 (PyYAML's
    YAML 1.1 rules would make them strings, which the strict number fields then refuse).
    """

    def construct_document(self, node):
        """Refuse a document whose alias expansion exceeds the node or depth limits, then construct it."""
        _expanded_size(node, limit("VICOPT_MAX_YAML_NODES"), limit("VICOPT_MAX_YAML_DEPTH"))
        return super().construct_document(node)

    def construct_mapping(self, node, deep=False):
        """Refuse a mapping that repeats a key (merge keys excepted), then construct it."""
        if isinstance(node, MappingNode):
            seen = {}
            for key_node, _ in node.value:
                if isinstance(key_node, ScalarNode) and key_node.tag != "tag:yaml.org,2002:merge":
                    key = self.construct_object(key_node, deep=True)
                    try:
                        hash(key)
                    except TypeError:
                        continue
                    if key in seen:
                        raise _Refused(f"repeats the key {key!r} (first at line {seen[key] + 1})", key_node)
                    seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def load_yaml(path: str | Path, what: str = "problem file") -> object:
    """Read one YAML document from ``path`` strictly (see the module docstring)."""
    p = Path(path)
    max_bytes = limit("VICOPT_MAX_YAML_BYTES")
    try:
        with open(p, "rb") as f:
            raw = f.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(what, str(p), f"cannot be read ({exc.strerror or exc})") from None
    if len(raw) > max_bytes:
        raise InputError(what, str(p), f"is larger than {max_bytes:,} bytes (VICOPT_MAX_YAML_BYTES)")
    return loads_yaml(raw, str(p), what)


def loads_yaml(raw: bytes, source: str = "<text>", what: str = "problem file") -> object:
    """:func:`load_yaml` of bytes already read.

    Parameters
    ----------
    raw : bytes
        The file's content (a UTF-8 byte-order mark is dropped).
    source : str, optional
        Name of the file, for errors.
    what : str, optional
        What the file is (``problem file``, ``sweep file``), the field named in errors.

    Returns
    -------
    object
        The parsed document.

    Raises
    ------
    InputError
        Not UTF-8, not valid YAML, a repeated key, nesting too deep or too many nodes.
    """
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line_no = raw[: exc.start].count(b"\n") + 1
        hint = " (it looks like UTF-16)" if raw[:2] in (b"\xff\xfe", b"\xfe\xff") or b"\x00" in raw[:64] else ""
        raise InputError(what, source,
                         f"is not UTF-8 text: byte 0x{raw[exc.start]:02x} at line {line_no}{hint}") from None
    try:
        return yaml.load(text, Loader=StrictLoader)  # a SafeLoader subclass
    except _Refused as exc:
        raise InputError(what, source, f"{exc.reason} at line {exc.problem_mark.line + 1}") from None
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        why = getattr(exc, "problem", None)
        raise InputError(what, source, f"is not valid YAML{line}" + (f": {why}" if why else "")) from None
    except RecursionError:
        raise InputError(what, source, "nests too deeply") from None


StrictLoader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))

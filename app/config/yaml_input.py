"""Reading an experiment file's YAML safely: bounded size, depth and expansion, no duplicate keys.

A YAML document is a graph: an alias points at an anchored node, so nine levels of nine
aliases each stand for 9^9 (387 million) nodes in a file of a few hundred bytes, and an alias
inside its own anchor makes a cycle. This reader composes the node graph once (with libyaml
when PyYAML has it), then walks it once, visiting every node a single time, to measure the
tree it stands for (nodes and depth, each node's counts computed once from its children's),
to find cycles, and to find duplicate keys. Only a document within the limits is turned into
Python values. Every refusal is one line naming the file and, where known, the line.

Numbers follow YAML 1.2 as well as 1.1: ``1e-4`` and ``3E8`` are floats (PyYAML alone reads
them as strings, because YAML 1.1 asks for a dot and a signed exponent). A plain number that the
two versions read differently is refused, naming both readings: a leading zero (``02400`` is
octal 1280 in YAML 1.1, decimal 2400 in 1.2), base 60 (``1:30`` is 90 in 1.1, text in 1.2),
``0b`` binary and ``_`` separators (text in 1.2).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

#: An experiment file larger than this is refused before it is read. Ten thousand probes, the
#: most an experiment may list, take about 0.6 MB.
MAX_FILE_BYTES = 2 * 1024 * 1024
#: Nodes in the document once every alias is expanded (the largest experiment has about 10^5).
MAX_NODES = 500_000
#: Nesting depth (an experiment nests about 7 deep).
MAX_DEPTH = 32
#: Duplicate keys listed before the rest are counted.
MAX_LISTED = 20

_Base: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Loader(_Base):  # type: ignore[misc, valid-type]
    """PyYAML's safe loader with YAML 1.2 floats."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


class YamlInputError(ValueError):
    """The file cannot be read as an experiment document; `problems` holds one line each."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = problems


Loc = tuple[str | int, ...]


def _line(node: yaml.Node) -> int:
    return int(node.start_mark.line) + 1


def _format(loc: Loc) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _kids(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [x for pair in node.value for x in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _path_of(node: yaml.Node, parent: dict[int, yaml.Node | None]) -> Loc:
    """Return the key path of a node from the parents recorded on the walk (for messages)."""
    loc: list[str | int] = []
    while (up := parent.get(id(node))) is not None:
        if isinstance(up, yaml.MappingNode):
            loc.extend(str(getattr(k, "value", "?")) for k, v in up.value if v is node)
        elif isinstance(up, yaml.SequenceNode):
            loc.extend(i for i, v in enumerate(up.value) if v is node)
        node = up
    return tuple(reversed(loc))


_INT = "tag:yaml.org,2002:int"
_FLOAT = "tag:yaml.org,2002:float"


def _base60(text: str) -> float:
    value = 0.0
    for part in text.split(":"):
        value = value * 60 + float(part)
    return value


def _versions_differ(node: yaml.ScalarNode) -> str | None:
    """Return how YAML 1.1 and 1.2 read a plain number differently, or None where they agree."""
    if node.style not in (None, "") or node.tag not in (_INT, _FLOAT):  # plain scalars only
        return None
    text = str(node.value)
    sign = -1 if text.startswith("-") else 1
    body = text.lstrip("+-").replace("_", "")
    if ":" in text:
        v = sign * _base60(body)
        value = int(v) if node.tag == _INT else v
        return f"{text!r} is base 60 ({value}) in YAML 1.1 and text in YAML 1.2: write {value}"
    if node.tag == _INT and body.startswith("0b"):
        value = sign * int(body[2:], 2)
        return f"{text!r} is binary ({value}) in YAML 1.1 and text in YAML 1.2: write {value}"
    if node.tag == _INT and len(body) > 1 and body.startswith("0") and body[1] != "x":
        octal, decimal = sign * int(body, 8), sign * int(body, 10)
        if octal == decimal:  # 00 to 07
            return None
        return (f"{text!r} is octal ({octal}) in YAML 1.1 and decimal ({decimal}) in YAML "
                f"1.2: write {decimal} (or {octal}) without the leading zero")  # fmt: skip
    if "_" in text:
        value = sign * (int(body, 0) if node.tag == _INT else float(body))
        return f"{text!r} is {value} in YAML 1.1 and text in YAML 1.2: write {value}"
    return None


def _event_line(ev: yaml.Event) -> int:
    mark = ev.start_mark
    return int(mark.line) + 1 if mark is not None else 1


def prescan(text: str, fname: str) -> list[str]:
    """Return the problems a stream of parser events shows at once: depth and node count.

    Cheaper than composing the document, and it stops at the first level too deep, so a
    megabyte of nesting costs microseconds.
    """
    loader = _Loader(text)
    depth = count = 0
    try:
        while loader.check_event():
            ev = loader.get_event()
            if isinstance(ev, yaml.CollectionStartEvent):
                depth += 1
                count += 1
                if depth > MAX_DEPTH:
                    return [f"{fname}:{_event_line(ev)}: nested more than {MAX_DEPTH} levels "
                            "deep; an experiment nests about 7"]  # fmt: skip
            elif isinstance(ev, yaml.CollectionEndEvent):
                depth -= 1
            elif isinstance(ev, yaml.ScalarEvent | yaml.AliasEvent):
                count += 1
            if count > MAX_NODES:
                return [f"{fname}:{_event_line(ev)}: more than {MAX_NODES} nodes; an "
                        "experiment needs far fewer"]  # fmt: skip
    finally:
        loader.dispose()
    return []


def inspect_nodes(root: yaml.Node, fname: str) -> list[str]:
    """Return the problems of a composed document: cycles, size, depth and duplicate keys.

    Each node is entered once (depth-first, without recursion); its expanded size and depth
    follow from its children's when it is left, so shared (aliased) nodes cost nothing extra.
    """
    collections = (yaml.MappingNode, yaml.SequenceNode)
    parent: dict[int, yaml.Node | None] = {id(root): None}
    measured: dict[int, tuple[int, int]] = {}  # node -> (expanded size, depth)
    entered = {id(root)}
    duplicates: list[tuple[yaml.Node, yaml.Node]] = []  # (mapping, repeated key)
    ambiguous: list[tuple[yaml.Node, yaml.Node, str]] = []  # (parent, number, the two readings)

    def enter(node: yaml.Node) -> None:
        if isinstance(node, yaml.MappingNode):
            seen: set[object] = set()
            for k, _ in node.value:
                key = getattr(k, "value", k)
                if isinstance(key, str) and key in seen:
                    duplicates.append((node, k))
                seen.add(key if isinstance(key, str) else id(k))

    enter(root)
    stack: list[tuple[yaml.Node, list[yaml.Node], int]] = [(root, _kids(root), 0)]
    while stack:
        node, kids, pos = stack[-1]
        if pos < len(kids):
            stack[-1] = (node, kids, pos + 1)
            child = kids[pos]
            cid = id(child)
            if cid in measured:
                continue
            if cid in entered:
                loc = _format(_path_of(node, parent))
                return [f"{fname}:{_line(child)}: {loc}: an alias refers to a node that "
                        "contains it (a cycle)"]  # fmt: skip
            parent[cid] = node
            if not isinstance(child, collections):
                measured[cid] = (1, 1)
                if isinstance(child, yaml.ScalarNode) and (why := _versions_differ(child)):
                    ambiguous.append((node, child, why))
                continue
            entered.add(cid)
            enter(child)
            stack.append((child, _kids(child), 0))
            continue
        stack.pop()
        size, depth = 1, 1
        for k in kids:
            ks, kd = measured[id(k)]
            size += ks
            depth = max(depth, kd + 1)
        measured[id(node)] = (size, depth)
        if size > MAX_NODES:
            return [f"{fname}:{_line(node)}: with its aliases expanded the document has "
                    f"more than {MAX_NODES} nodes; an experiment needs far fewer"]  # fmt: skip
        if depth > MAX_DEPTH:
            return [f"{fname}:{_line(node)}: nested more than {MAX_DEPTH} levels deep; an "
                    "experiment nests about 7"]  # fmt: skip
    problems = [
        f"{fname}:{_line(k)}: {_format((*_path_of(m, parent), str(k.value)))}: duplicate key"
        for m, k in duplicates[:MAX_LISTED]
    ]
    if len(duplicates) > MAX_LISTED:
        problems.append(f"{fname}: and {len(duplicates) - MAX_LISTED} more duplicate keys")
    for up, number, why in ambiguous[:MAX_LISTED]:
        at: Loc = _path_of(up, parent)
        if isinstance(up, yaml.MappingNode):  # the number is a value (or a key) of `up`
            at = (*at, *(str(getattr(k, "value", "?")) for k, v in up.value if number in (k, v)))
        elif isinstance(up, yaml.SequenceNode):
            at = (*at, *(i for i, v in enumerate(up.value) if v is number))
        problems.append(f"{fname}:{_line(number)}: {_format(at)}: {why}, or quote it as text")
    if len(ambiguous) > MAX_LISTED:
        problems.append(f"{fname}: and {len(ambiguous) - MAX_LISTED} more such numbers")
    return problems


def read_text(path: Path) -> str:
    """Return an experiment file's text, or raise YamlInputError (missing, a folder, too big)."""
    fname = str(path)
    try:
        if path.is_dir():
            raise YamlInputError([f"{fname}: is a directory, not an experiment file"])
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise YamlInputError([
                f"{fname}: {size} bytes; an experiment file is at most {MAX_FILE_BYTES} bytes"
            ])  # fmt: skip
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)  # the file may grow after stat
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise YamlInputError([f"{fname}: no such file"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise YamlInputError([f"{fname}: cannot read: {exc}"]) from None
    if len(raw) > MAX_FILE_BYTES:
        raise YamlInputError([f"{fname}: larger than {MAX_FILE_BYTES} bytes"])
    return text


def load_text(text: str, fname: str) -> tuple[Any, yaml.Node | None]:
    """Return the Python value of a YAML text and its root node, or raise YamlInputError.

    `fname` names the text in messages (a file name, or what the text came from).
    """
    if len(text.encode("utf-8")) > MAX_FILE_BYTES:
        raise YamlInputError([f"{fname}: larger than {MAX_FILE_BYTES} bytes"])
    loader = _Loader(text)
    try:
        problems = prescan(text, fname)
        if problems:
            raise YamlInputError(problems)
        node = loader.get_single_node()
        if node is None:
            return None, None
        problems = inspect_nodes(node, fname)
        if problems:
            raise YamlInputError(problems)
        return loader.construct_document(node), node
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{fname}:{mark.line + 1}" if mark is not None else fname
        problem = getattr(exc, "problem", None) or str(exc)
        raise YamlInputError([f"{where}: not valid YAML: {problem}"]) from None
    except (ValueError, TypeError, OverflowError) as exc:  # a scalar no constructor accepts
        if isinstance(exc, YamlInputError):
            raise
        raise YamlInputError([f"{fname}: not valid YAML: {exc}"]) from None
    finally:
        loader.dispose()

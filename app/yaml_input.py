"""Reading an experiment file's YAML safely: bounded size, depth and expansion, no duplicate keys.

A YAML document is a graph: an alias points at an anchored node, so nine levels of nine
aliases each stand for 9^9 (387 million) nodes in a file of a few hundred bytes, and an alias
inside its own anchor makes a cycle. This reader composes the node graph once (with libyaml
when PyYAML has it), then walks it once, visiting every node a single time, to measure the
tree it stands for (nodes and depth, each node's counts computed once from its children's),
to find cycles, and to find duplicate keys. Only a document within the limits is turned into
Python values. Every refusal is one line naming the file and, where known, the line.

Numbers follow YAML 1.2 as well as 1.1: ``1e-4`` and ``3E8`` are floats (PyYAML alone reads
them as strings, because YAML 1.1 asks for a dot and a signed exponent).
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


def _children(node: yaml.Node, loc: Loc) -> list[tuple[yaml.Node, Loc]]:
    if isinstance(node, yaml.MappingNode):
        out: list[tuple[yaml.Node, Loc]] = []
        for k, v in node.value:
            out.append((k, loc))
            out.append((v, (*loc, str(getattr(k, "value", "?")))))
        return out
    if isinstance(node, yaml.SequenceNode):
        return [(v, (*loc, i)) for i, v in enumerate(node.value)]
    return []


def inspect_nodes(root: yaml.Node, fname: str) -> list[str]:
    """Return the problems of a composed document: cycles, size, depth and duplicate keys.

    Each node is entered once (depth-first, without recursion); its expanded size and depth
    follow from its children's when it is left, so shared (aliased) nodes cost nothing extra.
    """
    grey, black = 1, 2
    colour: dict[int, int] = {id(root): grey}
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    problems: list[str] = []
    stack: list[tuple[yaml.Node, list[tuple[yaml.Node, Loc]]]] = [(root, _children(root, ()))]
    _duplicates(root, (), problems, fname)
    while stack:
        node, pending = stack[-1]
        if pending:
            child, loc = pending.pop()
            state = colour.get(id(child))
            if state == grey:
                return [f"{fname}:{_line(child)}: {_format(loc)}: an alias refers to a node "
                        "that contains it (a cycle)"]  # fmt: skip
            if state is None:
                colour[id(child)] = grey
                _duplicates(child, loc, problems, fname)
                stack.append((child, _children(child, loc)))
            continue
        stack.pop()
        kids = [id(c) for c, _ in _children(node, ())]
        size[id(node)] = 1 + sum(size[k] for k in kids)
        depth[id(node)] = 1 + max((depth[k] for k in kids), default=0)
        colour[id(node)] = black
        if size[id(node)] > MAX_NODES:
            return [f"{fname}:{_line(node)}: with its aliases expanded the document has "
                    f"more than {MAX_NODES} nodes; an experiment needs far fewer"]  # fmt: skip
        if depth[id(node)] > MAX_DEPTH:
            return [f"{fname}:{_line(node)}: nested more than {MAX_DEPTH} levels deep; an "
                    "experiment nests about 7"]  # fmt: skip
    return problems


def _duplicates(node: yaml.Node, loc: Loc, problems: list[str], fname: str) -> None:
    if not isinstance(node, yaml.MappingNode):
        return
    seen: set[str] = set()
    for k, _ in node.value:
        key = str(getattr(k, "value", k))
        if key in seen:
            problems.append(f"{fname}:{_line(k)}: {_format((*loc, key))}: duplicate key")
        seen.add(key)


def load_document(path: Path) -> tuple[Any, yaml.Node | None]:
    """Return the Python value of a YAML file and its root node, or raise YamlInputError."""
    fname = str(path)
    try:
        size = path.stat().st_size
        if path.is_dir():
            raise YamlInputError([f"{fname}: is a directory, not an experiment file"])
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
    loader = _Loader(text)
    try:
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

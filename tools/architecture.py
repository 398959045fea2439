"""The shape of the code: import circles, imports against the layers, private names imported
across modules, and the largest modules and functions.

    python tools/architecture.py            # the report
    python tools/architecture.py --edges    # and every module's imports

Every import statement counts, at module level or inside a function (a lazy import is still a
dependency: it is how most circles hide). Modules are named as installed (`quadprobe.*`: app/
is `quadprobe`, stimuli/ is `quadprobe.stimuli`).

The layers, lowest first; a module may import its own layer and those below (a module's
layer is that of the longest name below that starts it):

    0  quadprobe.stimuli, and the pure helpers (errors, ids, nofollow, progress, markdown,
       reports, psychometric, examples, the package root, whose API names load lazily), and
       quadprobe.meters (the meters' drivers and their emulator), and quadprobe.web (the
       page's scripts and the browser the tests drive)
    1  quadprobe.calibration (meters driven through a plan, the fits, the tables), and
       quadprobe.config: the domain objects, the value types and base of the schema's
       sections (fields), the bounds, rules, YAML input, locations, the session identity; the
       package's own names from `config.build` load lazily
    2  quadprobe.session: the core (the machine, recording, the resume's checks, the schedule,
       the windows, and `session.task`, the interface every task implements)
    3  quadprobe.tasks: one module per task, and the registry
    4  quadprobe.config.models, config.build, config.probes: the schema and the build, which
       ask every task for its section and checks
    5  quadprobe.session.runner, session.verify: what puts a session together from its
       task, and reads it back
    6  quadprobe.analysis, bids, bids_dataset, probe_table, preview, schemas, api
    7  quadprobe.benchmarks
    8  quadprobe.cli, quadprobe.__main__
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The layer of each part (its name after `quadprobe.`; "" is the package root).
LAYERS = {
    "": 0, "stimuli": 0, "errors": 0, "ids": 0, "nofollow": 0, "progress": 0, "markdown": 0,
    "psychometric": 0, "examples": 0, "reports": 0, "meters": 0, "web": 0,
    "config": 1, "calibration": 1,
    "session": 2,
    "tasks": 3,
    "config.models": 4, "config.build": 4, "config.probes": 4,
    "session.runner": 5, "session.verify": 5, "session.lightcheck": 5,
    "analysis": 6, "bids": 6, "bids_dataset": 6, "probe_table": 6, "preview": 6, "schemas": 6,
    "api": 6, "online": 6,
    "benchmarks": 7,
    "cli": 8, "__main__": 8,
}  # fmt: skip
#: Lazy names (PEP 562 `__getattr__`): the root's API and the configuration package's build,
#: a facade over the layers, not a dependency.
FACADE = {("quadprobe", "quadprobe.api"), ("quadprobe", "quadprobe.errors"),
          ("quadprobe.config", "quadprobe.config.build"),
          ("quadprobe.config", "quadprobe.config.probes")}  # fmt: skip


def modules(root: Path = ROOT) -> dict[str, Path]:
    """Return every module of the installed package by name, with its source file."""
    out: dict[str, Path] = {}
    for base, prefix in (
        (root / "app", ("quadprobe",)),
        (root / "stimuli", ("quadprobe", "stimuli")),
    ):
        for path in sorted(base.rglob("*.py")):
            parts = path.relative_to(base).with_suffix("").parts
            if base.name == "app" and parts[0] == "stimuli":
                continue
            name = ".".join((*prefix, *parts)).removesuffix(".__init__")
            out[name] = path
    return out


@dataclass
class Graph:
    """Modules, what each imports, and the private names imported across modules."""

    files: dict[str, Path]
    edges: dict[str, set[str]] = field(default_factory=lambda: defaultdict(set))
    private: list[tuple[str, str, str]] = field(default_factory=list)


def graph(root: Path = ROOT) -> Graph:
    """Return the import graph of the package (module docstring)."""
    files = modules(root)
    g = Graph(files)
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    source = ".".join([*base, *([node.module] if node.module else [])])
                else:
                    source = node.module or ""
                if not source.startswith("quadprobe"):
                    continue
                for alias in node.names:
                    target = f"{source}.{alias.name}"
                    target = target if target in files else source
                    if target in files and target != name:
                        g.edges[name].add(target)
                    private = alias.name.startswith("_") and not alias.name.startswith("__")
                    if private and target == source and source != name:
                        g.private.append((name, source, alias.name))
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in files and alias.name != name:
                        g.edges[name].add(alias.name)
    return g


def circles(g: Graph) -> list[list[str]]:
    """Return the import circles: strongly connected sets of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(g.files)))

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g.edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                out.append(sorted(part))

    for v in sorted(g.files):
        if v not in index:
            visit(v)
    return out


def layer_of(name: str) -> int:
    """Return a module's layer (module docstring); KeyError names a part with none."""
    parts = name.split(".")[1:]
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in LAYERS:
            return LAYERS[".".join(parts[:n])]
    if not parts:
        return LAYERS[""]
    raise KeyError(name)


def upward(g: Graph) -> list[tuple[str, str]]:
    """Return the imports of a module from a higher layer than its own."""
    return sorted((a, b) for a, targets in g.edges.items() for b in targets
                  if (a, b) not in FACADE and layer_of(b) > layer_of(a))  # fmt: skip


def sizes(g: Graph) -> tuple[list[tuple[int, str]], list[tuple[int, str]]]:
    """Return the modules by lines and the functions by lines, largest first."""
    mods, funcs = [], []
    for name, path in g.files.items():
        text = path.read_text(encoding="utf-8")
        mods.append((len(text.splitlines()), name))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                assert node.end_lineno is not None
                funcs.append((node.end_lineno - node.lineno + 1, f"{name}.{node.name}"))
    return sorted(mods, reverse=True), sorted(funcs, reverse=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--edges", action="store_true", help="list every module's imports")
    args = parser.parse_args(argv)
    g = graph()
    found = circles(g)
    print(f"{len(g.files)} modules; import circles: {len(found)}")
    for part in found:
        print(f"  {len(part)}: {' '.join(part)}")
    up = upward(g)
    print(f"imports against the layers: {len(up)}")
    for a, b in up:
        print(f"  {a} ({layer_of(a)}) imports {b} ({layer_of(b)})")
    print(f"private names imported across modules: {len(g.private)}")
    for a, b, n in g.private:
        print(f"  {a} imports {b}.{n}")
    mods, funcs = sizes(g)
    print("largest modules: " + ", ".join(f"{n} {m}" for n, m in mods[:6]))
    print("largest functions: " + ", ".join(f"{n} {f}" for n, f in funcs[:6]))
    if args.edges:
        for a in sorted(g.edges):
            print(f"{a} -> {' '.join(sorted(g.edges[a]))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

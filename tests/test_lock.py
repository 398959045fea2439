"""The locked toolchain: uv.lock agrees with pyproject.toml, and the environment running the
suite holds exactly the locked versions (what `make test` installs), nothing more or less."""

from __future__ import annotations

import importlib.metadata
import os
import tomllib
from pathlib import Path
from typing import Any

import pytest
from packaging.markers import Marker
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parent.parent
LOCK = tomllib.loads((ROOT / "uv.lock").read_text())
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
PACKAGES: list[dict[str, Any]] = LOCK["package"]
PROJECT = next(p for p in PACKAGES if p["name"] == "quadprobe")

#: `make test-latest` runs the suite in an environment of the newest allowed versions, on purpose
#: not the lock's; it says so with this variable, and the one test that compares the environment
#: with the lock is skipped there (pytest -ra lists the skip and its reason)
UNLOCKED = os.environ.get("QUADPROBE_UNLOCKED_ENV") == "1"


def _declared() -> set[tuple[str, str, str]]:
    """pyproject.toml's requirements as (name, specifier, marker), extras as uv writes them."""
    out = set()
    groups = {"": PYPROJECT["project"]["dependencies"]}
    groups.update(PYPROJECT["project"]["optional-dependencies"])
    for extra, reqs in groups.items():
        for text in reqs:
            req = Requirement(text)
            markers = [str(req.marker)] if req.marker else []
            if extra:
                markers.append(f"extra == '{extra}'")
            marker = str(Marker(" and ".join(markers))) if markers else ""
            out.add((canonicalize_name(req.name), str(req.specifier), marker))
    return out


def _locked_declarations() -> set[tuple[str, str, str]]:
    out = set()
    for entry in PROJECT["metadata"]["requires-dist"]:
        marker = str(Marker(entry["marker"])) if "marker" in entry else ""
        spec = str(SpecifierSet(entry.get("specifier", "")))
        out.add((canonicalize_name(entry["name"]), spec, marker))
    return out


def test_the_lock_was_made_from_pyproject_as_it_is() -> None:
    """What `uv lock --check` asks (without uv): the lock's record of the project's declared
    requirements is pyproject.toml's, so a range edited without `make lock` fails here."""
    declared, locked = _declared(), _locked_declarations()
    assert declared == locked, (
        f"pyproject.toml and uv.lock disagree (run `make lock`): only in pyproject.toml "
        f"{sorted(declared - locked)}, only in uv.lock {sorted(locked - declared)}"
    )
    assert PROJECT["metadata"].get("provides-extras") == sorted(
        PYPROJECT["project"]["optional-dependencies"]
    )
    assert LOCK["requires-python"] == PYPROJECT["project"]["requires-python"]


def _reachable(environment: dict[str, str]) -> dict[str, Version]:
    """The locked packages that `uv sync --extra test` installs for `environment` (a marker
    environment): the project's graph walked from its dependencies and its test extra."""
    by_name: dict[str, list[dict[str, Any]]] = {}
    for p in PACKAGES:
        by_name.setdefault(p["name"], []).append(p)

    def applies(dep: dict[str, Any]) -> bool:
        return "marker" not in dep or Marker(dep["marker"]).evaluate({**environment, "extra": ""})

    found: dict[str, Version] = {}
    todo = [d for d in PROJECT["dependencies"] + PROJECT["optional-dependencies"]["test"]]
    seen: set[tuple[str, str, tuple[str, ...]]] = set()
    while todo:
        dep = todo.pop()
        if not applies(dep):
            continue
        candidates = by_name[dep["name"]]
        if "version" in dep:
            candidates = [p for p in candidates if p["version"] == dep["version"]]
        assert len(candidates) == 1, f"the lock names {dep} ambiguously"
        pkg = candidates[0]
        key = (pkg["name"], pkg["version"], tuple(dep.get("extra", [])))
        if key in seen:
            continue
        seen.add(key)
        version = Version(pkg["version"])
        assert found.setdefault(pkg["name"], version) == version, f"two versions of {pkg['name']}"
        todo += pkg.get("dependencies", [])
        for extra in dep.get("extra", []):
            todo += pkg["optional-dependencies"][extra]
    return found


def test_every_locked_version_is_within_the_declared_ranges() -> None:
    """For each Python the lock resolves for, the versions it installs satisfy pyproject's
    ranges, so the wheel's metadata (the ranges) admits the tested set."""
    declared = {name: SpecifierSet(spec) for name, spec, _ in _declared()}
    for python in ("3.11.7", "3.12.0", "3.13.0", "3.14.0"):
        env = {"python_full_version": python, "python_version": python.rsplit(".", 1)[0],
               "sys_platform": "linux", "platform_system": "Linux"}  # fmt: skip
        versions = _reachable(env)
        for name, spec in declared.items():
            assert name in versions, f"{name} is declared but not locked for Python {python}"
            assert spec.contains(versions[name], prereleases=True), (python, name, spec)


@pytest.mark.skipif(UNLOCKED, reason="make test-latest: the newest allowed versions, not the lock")
def test_this_environment_holds_exactly_the_locked_set() -> None:
    """The environment running the suite is the lock's for this Python: every locked package at
    its locked version, and nothing else installed beside them and quadprobe."""
    expected = _reachable({})  # the running interpreter's own marker environment
    installed = {
        canonicalize_name(d.metadata["Name"]): Version(d.version)
        for d in importlib.metadata.distributions()
    }
    installed.pop("quadprobe", None)
    wrong = {
        n: (str(installed.get(n)), str(v)) for n, v in expected.items() if installed.get(n) != v
    }
    assert not wrong, f"installed vs locked (run `make test`, which syncs .venv): {wrong}"
    extra = sorted(set(installed) - set(expected))
    assert not extra, f"installed but not in the lock: {extra}"

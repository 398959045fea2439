"""Print how the running environment differs from uv.lock (for its Python): the packages at
another version than the lock's, and those installed beside or missing from the locked set.

    .venv-latest/bin/python tools/lock_drift.py     (make test-latest runs it)
"""

from __future__ import annotations

import importlib.metadata
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from packaging.utils import canonicalize_name
from packaging.version import Version

from tests.test_lock import _reachable


def main() -> int:
    locked = _reachable({})
    installed = {
        canonicalize_name(d.metadata["Name"]): Version(d.version)
        for d in importlib.metadata.distributions()
    }
    installed.pop("quadprobe", None)
    lines = [
        f"  {name}: {locked[name]} in the lock, {installed[name]} here"
        for name in sorted(set(locked) & set(installed))
        if locked[name] != installed[name]
    ]
    lines += [
        f"  {n}: not in the lock, {installed[n]} here" for n in sorted(set(installed) - set(locked))
    ]
    lines += [
        f"  {n}: {locked[n]} in the lock, not here" for n in sorted(set(locked) - set(installed))
    ]
    if lines:
        print(f"lock drift: {len(lines)} package(s) differ from uv.lock:")
        print("\n".join(lines))
    else:
        print("lock drift: none; every package is at the lock's version")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

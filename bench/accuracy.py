"""Error of each NumPy method against the 60-digit mpmath truth, case by case.

For every surface type and stiff case of tests/cases.py: about 80 sampled pixels (random hits,
silhouette and clip-edge hits, misses), compared with the truth. Columns: the largest normal
error in degrees, the largest relative error of t, and the hit/miss disagreements that are not
within 1e-3 px of an edge. Run from the repository root:

    PYTHONPATH=. python bench/accuracy.py [--out bench-output/accuracy.md]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mpmath as mp
import numpy as np

from stimuli.reference import SceneTracer
from stimuli.scene import Scene, SceneSurface
from tests import truth
from tests.cases import ALL_CASES, Case, sample_pixels

METHODS = (("robust", "fp64"), ("textbook", "fp64"), ("robust", "fp32"), ("textbook", "fp32"))


def errors(
    case: Case, method: str, precision: str, px: np.ndarray, py: np.ndarray
) -> tuple[float, float, int]:
    scene = Scene(case.name, (SceneSurface(case.quadric()),))
    tracer = SceneTracer(scene, case.camera, method=method, precision=precision)  # type: ignore[arg-type]
    hits = tracer.trace(px, py, shading=False)
    ts = case.truth()
    worst_n = worst_t = 0.0
    wrong = 0
    for m in range(len(px)):
        th = truth.hit(ts, case.camera, px[m], py[m])
        if (th is not None) != (hits.surface[m] >= 0):
            if not truth.near_edge(ts, case.camera, px[m], py[m]):
                wrong += 1
            continue
        if th is None or np.isnan(th.normal[0]):
            continue
        n = [hits.normal[i][m] for i in range(3)]
        if np.all(np.isfinite(n)):
            worst_n = max(worst_n, truth.angle_deg(n, th.normal))
        worst_t = max(worst_t, float(abs((mp.mpf(float(hits.t[m])) - th.t) / th.t)))
    return worst_n, worst_t, wrong


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench-output/accuracy.md"))
    args = ap.parse_args()
    head = (
        "| case | " + " | ".join(f"{m} {p}: normal deg / t rel / wrong" for m, p in METHODS) + " |"
    )
    lines = [head, "|---|" + "---|" * len(METHODS)]
    for k, case in enumerate(ALL_CASES):
        print(f"\r{k + 1}/{len(ALL_CASES)} {case.name:30s}", end="", file=sys.stderr, flush=True)
        px, py = sample_pixels(case, np.random.default_rng(11))
        cells = []
        for method, precision in METHODS:
            n, t, w = errors(case, method, precision, px, py)
            cells.append(f"{n:.1e} / {t:.1e} / {w}")
        lines.append(
            f"| {case.name}{' (stiff)' if case.stiff else ''} | " + " | ".join(cells) + " |"
        )
    print(file=sys.stderr)
    text = (
        f"Errors against mpmath at 60 digits, {len(ALL_CASES)} cases, about 80 pixels each "
        "(wrong = hit/miss disagreements farther than 1e-3 px from any edge)\n\n"
        + "\n".join(lines)
        + "\n"
    )
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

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

from stimuli import truth
from stimuli.cases import ALL_CASES, Case, sample_pixels
from stimuli.reference import SceneTracer
from stimuli.scene import Scene, SceneSurface

METHODS = (
    ("robust", "fp64"),
    ("textbook", "fp64"),
    ("robust", "fp32"),
    ("textbook", "fp32"),
    ("glsl", "fp64"),
    ("glsl", "fp32"),
    ("glsl", "auto"),
)


class _Hits:
    """Per-sample surface, t and normal, from the NumPy tracer or a GLSL G-buffer."""

    def __init__(self, surface: np.ndarray, t: np.ndarray, normal: tuple[np.ndarray, ...]) -> None:
        self.surface, self.t, self.normal = surface, t, normal


def _glsl_hits(
    renderer: object, case: Case, precision: str, px: np.ndarray, py: np.ndarray
) -> _Hits:
    from stimuli.gl.precision import choose_precision

    scene = Scene(case.name, (SceneSurface(case.quadric()),))
    if precision == "auto":
        precision = choose_precision(scene, case.camera)[0]
    g = renderer.gbuffer(scene, case.camera, precision=precision)  # type: ignore[attr-defined]
    i, j = (px - 0.5).astype(int), (py - 0.5).astype(int)
    n = g.full("normal")[j, i]
    return _Hits(g.full("surface")[j, i], g.full("t")[j, i], (n[:, 0], n[:, 1], n[:, 2]))


def errors(
    case: Case, method: str, precision: str, px: np.ndarray, py: np.ndarray, renderer: object = None
) -> tuple[float, float, int]:
    """Return the worst normal error (deg), worst relative t error, and wrong hit/miss count."""
    scene = Scene(case.name, (SceneSurface(case.quadric()),))
    if method == "glsl":
        hits: object = _glsl_hits(renderer, case, precision, px, py)
    else:
        tracer = SceneTracer(scene, case.camera, method=method, precision=precision)  # type: ignore[arg-type]
        hits = tracer.trace(px, py, shading=False)
    ts = case.truth()
    worst_n = worst_t = 0.0
    wrong = 0
    surface, t, normal = hits.surface, hits.t, hits.normal  # type: ignore[attr-defined]
    for m in range(len(px)):
        th = truth.hit(ts, case.camera, px[m], py[m])
        if (th is not None) != (surface[m] >= 0):
            if not truth.near_edge(ts, case.camera, px[m], py[m]):
                wrong += 1
            continue
        if th is None or np.isnan(th.normal[0]):
            continue
        n = [normal[i][m] for i in range(3)]
        if np.all(np.isfinite(n)):
            worst_n = max(worst_n, truth.angle_deg(n, th.normal))
        worst_t = max(worst_t, float(abs((mp.mpf(float(t[m])) - th.t) / th.t)))
    return worst_n, worst_t, wrong


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench-output/accuracy.md"))
    args = ap.parse_args()
    head = (
        "| case | " + " | ".join(f"{m} {p}: normal deg / t rel / wrong" for m, p in METHODS) + " |"
    )
    lines = [head, "|---|" + "---|" * len(METHODS)]
    from stimuli.gl.context import headless_context
    from stimuli.gl.renderer import GLRenderer

    context = headless_context()
    renderer = GLRenderer(context.ctx)
    for k, case in enumerate(ALL_CASES):
        print(f"\r{k + 1}/{len(ALL_CASES)} {case.name:30s}", end="", file=sys.stderr, flush=True)
        px, py = sample_pixels(case, np.random.default_rng(11))
        cells = []
        for method, precision in METHODS:
            n, t, w = errors(case, method, precision, px, py, renderer)
            cells.append(f"{n:.1e} / {t:.1e} / {w}")
        lines.append(
            f"| {case.name}{' (stiff)' if case.stiff else ''} | " + " | ".join(cells) + " |"
        )
    print(file=sys.stderr)
    text = (
        f"Renderer for the glsl columns: {context.renderer}.\n\n"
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

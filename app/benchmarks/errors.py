"""A method's errors: against the float64 reference over every pixel, and against mpmath at
sampled pixels."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadprobe.benchmarks.cases import sample_gbuffer_pixels
from quadprobe.benchmarks.catalogue import EDGE_PX
from quadprobe.stimuli import truth
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.comparison import GBufferErrors, array_errors, summarise_errors
from quadprobe.stimuli.gbuffer import GBuffer
from quadprobe.stimuli.orientation import angle_between_deg


@dataclass
class FullArrays:
    """A G-buffer's hit, t, normal and luminance over the whole screen."""

    hit: NDArray[np.bool_]
    t: NDArray[np.float64]
    normal: NDArray[np.float64]
    luminance: NDArray[np.float64]

    @classmethod
    def of(cls, g: GBuffer) -> FullArrays:
        return cls(g.full("hit"), g.full("t"), g.full("normal"), g.full("luminance"))  # type: ignore[arg-type]


def compare_full(got: FullArrays, ref: FullArrays) -> GBufferErrors:
    """Return the errors of a G-buffer against the reference's, over every pixel."""
    return array_errors(got.hit, got.t, got.normal, ref.hit, ref.t, ref.normal)


class TruthSamples:
    """Sampled pixels of a scene with their mpmath hits (computed once, shared by methods)."""

    def __init__(self, surface: truth.TruthSurface, camera: Camera, ref: GBuffer) -> None:
        self.surface, self.camera = surface, camera
        self.px, self.py = sample_gbuffer_pixels(ref, np.random.default_rng(11))
        self.hits = [
            truth.hit(surface, camera, x, y) for x, y in zip(self.px, self.py, strict=True)
        ]
        self._edge: dict[int, bool] = {}

    def near_edge(self, m: int) -> bool:
        if m not in self._edge:
            self._edge[m] = truth.near_edge(
                self.surface, self.camera, self.px[m], self.py[m], EDGE_PX
            )
        return self._edge[m]

    def errors(
        self, hit: NDArray[np.bool_], t: NDArray[np.float64], normal: NDArray[np.float64]
    ) -> GBufferErrors:
        """Return the errors of per-sample (hit, t, normal) against mpmath; wrong = mismatch."""
        angs, trels, wrong = [], [], 0
        for m, th in enumerate(self.hits):
            if (th is not None) != bool(hit[m]):
                wrong += 0 if self.near_edge(m) else 1
                continue
            if th is None:
                continue
            trels.append(truth.relative_error(float(t[m]), th.t))
            n = normal[m]
            if not np.isnan(th.normal[0]) and np.all(np.isfinite(n)):
                angs.append(float(angle_between_deg(n, th.normal)))
        return summarise_errors(np.array(angs), np.array(trels), wrong)

    def errors_of(self, full: FullArrays) -> GBufferErrors:
        """Return the errors of a whole-screen G-buffer at the sampled pixel centres."""
        i = (self.px - 0.5).astype(int)
        j = (self.py - 0.5).astype(int)
        return self.errors(full.hit[j, i], full.t[j, i], full.normal[j, i])

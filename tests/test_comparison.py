"""G-buffer comparison over the traced windows gives the whole screen's answer."""

from __future__ import annotations

import numpy as np

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.comparison import array_errors, gbuffer_errors, normal_errors_deg
from quadprobe.stimuli.geometry import make_surface
from quadprobe.stimuli.orientation import angle_between_deg
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.tracer import render_gbuffer

CAM = Camera(200, 150, 400.0)


def _sphere(x: float, r: float = 60.0) -> Scene:
    surf = make_surface("sphere", semi_axes=[r], translate=[x, 10.0, 800.0])
    return Scene("s", (SceneSurface(surf),))


def test_windowed_comparison_equals_the_full_screen_one() -> None:
    # two spheres whose traced windows overlap only in part (and one off to the side)
    a, b = render_gbuffer(_sphere(-20.0), CAM), render_gbuffer(_sphere(15.0, 62.0), CAM)
    assert a.window != b.window
    full = array_errors(a.full("hit"), a.full("t"), a.full("normal"),  # type: ignore[arg-type]
                        b.full("hit"), b.full("t"), b.full("normal"))  # type: ignore[arg-type]  # fmt: skip
    assert gbuffer_errors(a, b) == full
    assert full.hit_mismatch > 0 and full.normal_max_deg > 1.0  # the test compares something
    both = a.full("hit") & b.full("hit")
    expect = angle_between_deg(a.full("normal")[both], b.full("normal")[both])  # type: ignore[index]
    np.testing.assert_array_equal(normal_errors_deg(a, b), expect)


def test_over_fills_outside_the_traced_window() -> None:
    g = render_gbuffer(_sphere(0.0), CAM)
    i_lo, i_hi, j_lo, j_hi = g.window
    rect = (i_lo - 3, i_hi - 5, j_lo + 2, j_hi + 4)
    got = g.over("t", rect)
    np.testing.assert_array_equal(got, g.full("t")[rect[2] : rect[3], rect[0] : rect[1]])
    hit = g.over("hit", (0, 5, 0, 5))
    assert hit.dtype == np.bool_ and not hit.any()
    assert (g.over("surface", (0, 2, 0, 2)) == -1).all()
    assert (g.over("luminance", (0, 2, 0, 2)) == g.background_luminance).all()

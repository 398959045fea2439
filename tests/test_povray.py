"""POV-Ray draws the demo's egg as quadprobe does: an independent renderer of the same surface.

POV-Ray (Debian's package; installed by tools/system-deps.sh) intersects rays in double
precision with its own code. At pixel centres its outline is quadprobe's exactly: a centre
could fall on different sides only within rounding (about 1e-12 px) of the silhouette, which
none of the egg's ~1,200 outline pixels comes near. Its Lambert shading, encoded to 8 bits
through sRGB, may round to the next code where the two computations straddle a half code, so
codes agree within 1 and differ in a small fraction of pixels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from quadprobe.benchmarks.povray import ellipsoid_scene, povray_binary, render_with_povray
from quadprobe.config import build_experiment
from quadprobe.stimuli.cache import RENDERS

DEMO = Path(__file__).resolve().parent.parent / "experiments" / "demo.yaml"

needs_povray = pytest.mark.skipif(povray_binary() is None, reason="povray is not installed")


@needs_povray
def test_povray_draws_the_demo_egg_like_quadprobe(tmp_path: Path) -> None:
    exp, _ = build_experiment(DEMO, resolve=False)
    scene = exp.scenes["egg"]
    png = render_with_povray(scene, exp.camera, tmp_path)
    pov = np.asarray(Image.open(png).convert("RGB"))
    assert (pov[..., 0] == pov[..., 1]).all() and (pov[..., 1] == pov[..., 2]).all()  # grey
    pov_codes = pov[..., 0].astype(int)
    g = RENDERS.reference(scene, exp.camera)
    hit = g.full("hit").astype(bool)
    assert int(((pov_codes > 0) != hit).sum()) == 0  # the same outline at every pixel centre
    ours = exp.encoding.to_8bit(g.full("luminance").astype(np.float64)).astype(int)
    diff = np.abs(pov_codes - ours)[hit]
    assert diff.max() <= 1 and np.mean(diff > 0) < 0.01


def test_scene_file_refuses_what_it_cannot_express() -> None:
    exp, _ = build_experiment(DEMO, resolve=False)
    with pytest.raises(ValueError, match="not an unclipped ellipsoid"):
        ellipsoid_scene(exp.scenes["saddle"], exp.camera)
    text = ellipsoid_scene(exp.scenes["egg"], exp.camera)
    assert "right <1920, 0, 0>" in text and "up <0, 1080, 0>" in text

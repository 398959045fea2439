"""Writes docs/figures/shape_setting_response.png: the shape_setting task's response screen
(the egg of experiments/shape_setting.yaml, its first probe there, the marker at +0.37), drawn
by the session's composer headless and cropped to the stimulus and the scale.

    .venv/bin/python tools/shape_setting_figure.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from quadprobe.config import build_experiment
from quadprobe.session.compositor import FrameComposer
from quadprobe.session.machine import FrameSpec
from quadprobe.session.windows import HeadlessWindow
from quadprobe.stimuli.gl.context import headless_context
from quadprobe.tasks.shape_setting import PROMPT, Scale

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    exp, probes = build_experiment(ROOT / "experiments" / "shape_setting.yaml")
    context = headless_context()
    try:
        composer = FrameComposer(context.ctx, scenes=exp.scenes, camera=exp.camera,
                                 encoding=exp.encoding, background_luminance=0.05,
                                 probe_luminance=1.0, dither=exp.display.dither)  # fmt: skip
        window = HeadlessWindow(60.0, composer=composer)
        probe = next(p for p in probes if p.spec.scene == "egg")
        window.prepare("egg")
        scale = Scale(exp.camera.width, exp.camera.height)
        xy = (float(probe.point.image_xy[0]), float(probe.point.image_xy[1]))
        window.draw(FrameSpec(scene_id="egg", probe_xy=xy, probe_radius_px=3.0,
                              phase="response", labels=scale.labels(),
                              gauge_circle=scale.track(), gauge_stick=scale.marker(0.37),
                              prompt=f"shape index +0.37    {PROMPT}"))  # fmt: skip
        w, h = exp.camera.width, exp.camera.height
        image = np.frombuffer(window.read(), dtype=np.uint8).reshape(h, w)[::-1]
        out = ROOT / "docs" / "figures" / "shape_setting_response.png"
        Image.fromarray(image[300:, 300:-300]).save(out, optimize=True)
        print(f"wrote {out}")
    finally:
        context.release()


if __name__ == "__main__":
    main()

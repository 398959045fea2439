"""The kernel in the participant's browser: headless Chromium (Debian's, driven by Playwright,
WebGL2 on SwiftShader) draws every example scene's G-buffer with the WebGL2 dialect of
quadric.frag; at sampled pixels it is within 1e-5 relative depth and 0.05 deg of the engine's
float64 values, hits and misses alike (samples off silhouettes and steeper than 80 deg, where
float32 is not meant to agree: `reference_samples`). A page told its highp has 10 bits refuses.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from quadprobe.config import build_experiment
from quadprobe.examples import example_files
from quadprobe.stimuli.gl.webgl import (
    DEPTH_TOLERANCE,
    NORMAL_TOLERANCE_DEG,
    reference_samples,
    web_drawable,
    web_features,
    web_fragment_source,
    web_uniforms,
    web_vertex_source,
)

ROOT = Path(__file__).resolve().parent.parent
KERNEL_JS = (ROOT / "app" / "web" / "kernel.js").read_text()

CHECK = """([vert, frag, unis, w, h, samples]) => {
    const gl = document.getElementById('c').getContext('webgl2');
    const K = window.QuadprobeKernel;
    const prog = K.program(gl, vert, frag);
    K.setUniforms(gl, prog, unis);
    const words = K.drawGBuffer(gl, prog, w, h);
    gl.deleteProgram(prog);
    return K.compareSamples(words, w, h, samples);
}"""


@pytest.fixture(scope="module")
def page():
    from quadprobe.web.browser import chromium

    with chromium() as browser:
        p = browser.new_page()
        p.set_content("<canvas id=c></canvas>")
        p.add_script_tag(content=KERNEL_JS)
        yield p


def _scenes(drawable: bool):
    out = []
    for path in example_files():
        if path.suffix != ".yaml":
            continue
        exp, _ = build_experiment(path, resolve=False)
        out += [(f"{path.stem}/{sid}", exp, scene) for sid, scene in exp.scenes.items()
                if (web_drawable(scene, exp.camera) is None) == drawable]  # fmt: skip
    return out


SCENES = _scenes(True)
REFUSED = _scenes(False)


def test_the_scenes_float32_cannot_draw_are_the_stiff_ones_and_say_why() -> None:
    """The browser has float32 alone: the scenes for which the lab's `auto` picks float64 (the
    stiff cases, made to need it) are refused, with their predicted error; every other
    example scene is drawn."""
    assert {label.split("/")[0] for label, *_ in REFUSED} == {"stiff"}
    assert len(REFUSED) == 8 and len(SCENES) >= 60
    for label, exp, scene in REFUSED:
        why = web_drawable(scene, exp.camera)
        assert why is not None and "float32 would draw it" in why and "float64" in why, label


@pytest.mark.parametrize(("label", "exp", "scene"), SCENES, ids=[s[0] for s in SCENES])
def test_every_example_scene_in_the_browser_matches_the_engine(page, label, exp, scene) -> None:
    camera = scene.camera_of(exp.camera)
    samples = reference_samples(scene, camera, count=1500)
    got = page.evaluate(CHECK, [web_vertex_source(),
                                web_fragment_source(web_features(scene, gbuffer=True)),
                                web_uniforms(scene, camera), camera.width, camera.height,
                                samples])  # fmt: skip
    assert got["samples"] == len(samples) >= 500, label
    assert got["wrong"] == 0, (label, got)
    assert got["depth"] <= DEPTH_TOLERANCE, (label, got)
    assert got["normal"] <= NORMAL_TOLERANCE_DEG, (label, got)


def test_the_browser_reports_highp_as_float32(page) -> None:
    got = page.evaluate("""() => {
        const gl = document.getElementById('c').getContext('webgl2');
        return [window.QuadprobeKernel.highpPrecision(gl), gl.getParameter(gl.VERSION)];
    }""")
    assert got[0] == {"precision": 23, "rangeMin": 127, "rangeMax": 127}
    assert got[1].startswith("WebGL 2.0")


def test_a_browser_whose_highp_has_10_bits_is_refused() -> None:
    """A page told (by a stand-in for the browser's answer) that highp has 10 mantissa bits, as
    mediump has on many phones: the kernel's check names the problem; the real answer passes."""
    from quadprobe.web.browser import chromium

    fake = """
    const real = WebGL2RenderingContext.prototype.getShaderPrecisionFormat;
    WebGL2RenderingContext.prototype.getShaderPrecisionFormat = function (shader, kind) {
        const f = real.call(this, shader, kind);
        return kind === this.HIGH_FLOAT ? {precision: 10, rangeMin: 15, rangeMax: 15} : f;
    };"""
    ask = """() => window.QuadprobeKernel.browserProblems(
        document.getElementById('c').getContext('webgl2'))"""
    with chromium() as browser:
        honest = browser.new_page()
        honest.set_content("<canvas id=c></canvas>")
        honest.add_script_tag(content=KERNEL_JS)
        assert honest.evaluate(ask) == []
        told = browser.new_page()
        told.set_content("<canvas id=c></canvas>")
        told.evaluate(f"() => {{ {fake} }}")
        told.add_script_tag(content=KERNEL_JS)
        problems = told.evaluate(ask)
    assert len(problems) == 1 and "10 mantissa bits" in problems[0] and "float32" in problems[0]

"""Debian's Chromium, driven by Playwright for Python: headless, WebGL2 on SwiftShader.

Playwright's own browsers are never downloaded (`playwright install` is not run); the system's
`chromium` is its executable, with `--enable-unsafe-swiftshader` so that headless WebGL2 has a
renderer (SwiftShader: IEEE float32 for highp).
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator
from typing import Any

#: Where Debian's package puts the browser.
CHROMIUM_NAMES = ("chromium", "chromium-browser")

#: The flags headless WebGL2 needs without a GPU.
CHROMIUM_ARGS = ("--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--ignore-gpu-blocklist")


class BrowserError(RuntimeError):
    """No browser to run the online study in, and why."""


def chromium_path() -> str:
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    raise BrowserError(
        "no Chromium on this machine: apt-get install chromium (make test installs it as root)"
    )


@contextlib.contextmanager
def chromium(headless: bool = True) -> Iterator[Any]:
    """A Playwright browser on the system's Chromium; closed on exit."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise BrowserError(
            "Playwright for Python is not installed (it is in the test extra: make test)"
        ) from None
    path = chromium_path()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=path, headless=headless,
                                    args=list(CHROMIUM_ARGS))  # fmt: skip
        try:
            yield browser
        finally:
            browser.close()


#: The page-side G-buffer check (kernel.js loaded): compile, set the engine's uniforms, draw at
#: a scale, compare the sampled pixels; with the draw's milliseconds.
_GBUFFER_CHECK = """([vert, frag, unis, w, h, samples, scale]) => {
    const gl = document.getElementById('c').getContext('webgl2');
    const K = window.QuadprobeKernel;
    const prog = K.program(gl, vert, frag);
    K.setUniforms(gl, prog, unis);
    K.setScale(gl, prog, scale, w, h);
    const t0 = performance.now();
    const words = K.drawGBuffer(gl, prog, w, h);
    const ms = performance.now() - t0;
    gl.deleteProgram(prog);
    return Object.assign(K.compareSamples(words, w, h, samples), {ms});
}"""


def kernel_page(browser: Any) -> Any:
    """A page with a canvas and the kernel's script, for `gbuffer_check`."""
    from importlib import resources

    page = browser.new_page()
    page.set_content("<canvas id=c></canvas>")
    script = resources.files("quadprobe.web").joinpath("kernel.js").read_text(encoding="utf-8")
    page.add_script_tag(content=script)
    return page


def gbuffer_check(page: Any, scene: Any, camera: Any, samples: list[list[float]],
                  scale: float = 1.0) -> dict[str, Any]:  # fmt: skip
    """Draw a scene's G-buffer in the page (`kernel_page`) at `scale` times the design's size
    and compare it with `reference_samples`: samples, wrong, depth, normal (deg), ms."""
    from quadprobe.stimuli.gl.webgl import (
        web_features,
        web_fragment_source,
        web_uniforms,
        web_vertex_source,
    )

    w, h = round(camera.width * scale), round(camera.height * scale)
    source = web_fragment_source(web_features(scene, gbuffer=True))
    args = [web_vertex_source(), source, web_uniforms(scene, camera), w, h, samples, scale]
    return dict(page.evaluate(_GBUFFER_CHECK, args))

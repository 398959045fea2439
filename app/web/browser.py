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

"""Renders of scenes held once per process, keyed by the scene's resolved content.

Validation (probe grids), the stimulus QA, previews, the analysis and the session window all
need the same renders of the same scenes. `RenderCache` keeps each one under a key computed
from everything that determines it (`content_key`: every field of the scene's dataclasses,
array bytes included, except the scene's id; the camera; the precision; for images the display
encoding and dithering), so a scene is traced once whoever asks, and a changed scene can never
be served an old render. Arrays handed out are read-only, because every caller shares them.

The cache holds at most `max_bytes` (least recently used renders are dropped first).
"""

from __future__ import annotations

import dataclasses
import hashlib
import struct
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.gbuffer import GBuffer
from quadprobe.stimuli.prepare import Precision
from quadprobe.stimuli.scene import Scene
from quadprobe.stimuli.tracer import render_gbuffer

#: What one process keeps at most: a 1920 x 1080 reference G-buffer is about 270 MB when a
#: surface fills the screen, so this holds a few full-screen scenes or many small ones.
DEFAULT_MAX_BYTES = 1 << 30


def _feed(h: Any, obj: object) -> None:
    """Feed a canonical, typed encoding of obj to the hash h."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(b"D" + type(obj).__qualname__.encode() + b"(")
        for f in dataclasses.fields(obj):
            if isinstance(obj, Scene) and f.name == "id":
                continue  # a name: it changes nothing drawn
            h.update(f.name.encode() + b"=")
            _feed(h, getattr(obj, f.name))
        h.update(b")")
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(b"A" + a.dtype.str.encode() + repr(a.shape).encode())
        h.update(a.tobytes())
    elif isinstance(obj, bool | None):
        h.update(b"B" + repr(obj).encode())
    elif isinstance(obj, int):
        h.update(b"I" + str(obj).encode() + b";")
    elif isinstance(obj, float | np.floating):
        h.update(b"F" + struct.pack("<d", float(obj)))
    elif isinstance(obj, str):
        h.update(b"S" + str(len(obj)).encode() + b":" + obj.encode())
    elif isinstance(obj, bytes):
        h.update(b"Y" + str(len(obj)).encode() + b":" + obj)
    elif isinstance(obj, tuple | list):
        h.update(b"L" + str(len(obj)).encode() + b"[")
        for item in obj:
            _feed(h, item)
        h.update(b"]")
    elif isinstance(obj, dict):
        h.update(b"M" + str(len(obj)).encode() + b"{")
        for k in sorted(obj, key=repr):
            _feed(h, k)
            _feed(h, obj[k])
        h.update(b"}")
    else:
        raise TypeError(f"content_key cannot encode a {type(obj).__name__}")


def content_key(*parts: object) -> str:
    """Return the sha256 (hex) of the resolved content of the given objects."""
    h = hashlib.sha256()
    for part in parts:
        _feed(h, part)
    return h.hexdigest()


def _freeze(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def _nbytes(value: object) -> int:
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    if isinstance(value, GBuffer):
        return sum(int(v.nbytes) for v in vars(value).values() if isinstance(v, np.ndarray))
    return 0


class RenderCache:
    """Reference G-buffers and display images of scenes, each computed once (see module doc)."""

    def __init__(self, max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        self.max_bytes = max_bytes
        self._items: OrderedDict[tuple[str, str], object] = OrderedDict()
        self._bytes = 0
        self.hits = 0
        self.misses = 0

    def _get(self, kind: str, key: str, make: Callable[[], object]) -> object:
        k = (kind, key)
        if k in self._items:
            self._items.move_to_end(k)
            self.hits += 1
            return self._items[k]
        self.misses += 1
        value = make()
        self._put(k, value)
        return value

    def _put(self, k: tuple[str, str], value: object) -> None:
        size = _nbytes(value)
        if k in self._items:
            self._bytes -= _nbytes(self._items.pop(k))
        if size > self.max_bytes:
            return  # larger than the whole cache: handed out, not kept
        self._items[k] = value
        self._bytes += size
        while self._bytes > self.max_bytes:
            _, old = self._items.popitem(last=False)
            self._bytes -= _nbytes(old)

    def reference(self, scene: Scene, camera: Camera, precision: Precision = "fp64") -> GBuffer:
        """Return the NumPy reference G-buffer of a scene (robust method), rendered once."""

        def make() -> GBuffer:
            g = render_gbuffer(scene, camera, precision=precision)
            for a in g.held_arrays():
                _freeze(a)
            return g

        key = content_key(scene, scene.camera_of(camera), precision)
        g = self._get("reference", key, make)
        assert isinstance(g, GBuffer)
        return g

    @staticmethod
    def image_key(
        scene: Scene, camera: Camera, encoding: object, precision: Precision, dither: bool
    ) -> str:
        """Return the key of a display image: the scene, camera, encoding, precision, dither."""
        key = getattr(encoding, "key", None)
        enc = key() if callable(key) else encoding
        return content_key(scene, scene.camera_of(camera), enc, precision, dither)

    def put_image(self, key: str, codes: NDArray[np.uint8]) -> None:
        """Keep the 8-bit display image rendered under `key` (a copy, read-only)."""
        self._put(("image", key), _freeze(np.array(codes, dtype=np.uint8, copy=True)))

    def image(self, key: str) -> NDArray[np.uint8] | None:
        """Return the display image kept under `key`, or None."""
        k = ("image", key)
        if k not in self._items:
            return None
        self._items.move_to_end(k)
        self.hits += 1
        codes = self._items[k]
        assert isinstance(codes, np.ndarray)
        return codes

    @property
    def nbytes(self) -> int:
        """Return the bytes held now."""
        return self._bytes

    def clear(self) -> None:
        """Drop everything."""
        self._items.clear()
        self._bytes = 0


#: The process's cache: what validation, the QA, previews, analyses and windows share.
RENDERS = RenderCache()

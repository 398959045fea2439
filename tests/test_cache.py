"""The render cache: one render per scene content, never a stale one, bounded in memory."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from quadprobe.stimuli.cache import RenderCache, content_key
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.colour import DisplayEncoding
from quadprobe.stimuli.geometry import make_surface
from quadprobe.stimuli.scene import Light, Scene, SceneSurface
from quadprobe.stimuli.tracer import render_gbuffer

CAM = Camera(160, 120, 300.0)


def _scene(name: str = "s", radius: float = 40.0, z: float = 600.0) -> Scene:
    return Scene(
        name, (SceneSurface(make_surface("sphere", semi_axes=[radius], translate=[0, 0, z])),)
    )


def test_key_follows_everything_drawn_and_not_the_scene_name() -> None:
    base = content_key(_scene(), CAM, "fp64")
    assert content_key(_scene("other name"), CAM, "fp64") == base
    assert (
        content_key(_scene(radius=40.000000001), CAM, "fp64") != base
    )  # a change in the ninth digit
    assert content_key(_scene(z=601.0), CAM, "fp64") != base
    assert content_key(replace(_scene(), light=Light(slant_deg=31.0)), CAM, "fp64") != base
    assert content_key(replace(_scene(), antialias=2), CAM, "fp64") != base
    assert content_key(_scene(), Camera(160, 120, 301.0), "fp64") != base
    assert content_key(_scene(), CAM, "fp32") != base
    # the parts are typed: a float and an int, a string and its bytes do not collide
    assert content_key(1.0) != content_key(1) and content_key("a") != content_key(b"a")
    assert content_key(("ab", "c")) != content_key(("a", "bc"))
    with pytest.raises(TypeError, match="cannot encode"):
        content_key(object())


def test_reference_is_rendered_once_and_equals_a_fresh_render() -> None:
    cache = RenderCache()
    g = cache.reference(_scene(), CAM)
    again = cache.reference(_scene("renamed"), CAM)
    assert again is g and cache.misses == 1 and cache.hits == 1
    fresh = render_gbuffer(_scene(), CAM)
    for name in ("hit", "surface", "t", "normal", "luminance", "slant_deg", "tilt_deg"):
        np.testing.assert_array_equal(getattr(g, name), getattr(fresh, name))
    with pytest.raises(ValueError, match="read-only"):
        g.t[0, 0] = 1.0  # shared: nobody can change what others will be handed
    assert cache.reference(_scene(radius=41.0), CAM) is not g and cache.misses == 2


def test_images_are_kept_by_scene_camera_encoding_precision_and_dither() -> None:
    cache = RenderCache()
    codes = np.arange(12, dtype=np.uint8).reshape(3, 4)
    key = cache.image_key(_scene(), CAM, DisplayEncoding("sRGB"), "fp32", False)
    cache.put_image(key, codes)
    codes[0, 0] = 99  # the cache holds its own copy
    got = cache.image(key)
    assert got is not None and got[0, 0] == 0 and not got.flags.writeable
    for other in (
        cache.image_key(_scene(), CAM, DisplayEncoding("BT.1886"), "fp32", False),
        cache.image_key(_scene(), CAM, DisplayEncoding("sRGB"), "fp64", False),
        cache.image_key(_scene(), CAM, DisplayEncoding("sRGB"), "fp32", True),
        cache.image_key(_scene(radius=39.0), CAM, DisplayEncoding("sRGB"), "fp32", False),
    ):
        assert other != key and cache.image(other) is None


def test_least_recently_used_renders_go_first_within_the_byte_limit() -> None:
    cache = RenderCache(max_bytes=3000)
    a, b, c = (cache.image_key(_scene(radius=r), CAM, "sRGB", "fp32", False) for r in (1, 2, 3))
    cache.put_image(a, np.zeros(1000, dtype=np.uint8))
    cache.put_image(b, np.zeros(1000, dtype=np.uint8))
    assert cache.image(a) is not None  # a is now the most recent
    cache.put_image(c, np.zeros(1500, dtype=np.uint8))  # 3500 bytes: the oldest (b) goes
    assert cache.image(b) is None and cache.image(a) is not None and cache.image(c) is not None
    assert cache.nbytes == 2500
    big = cache.image_key(_scene(radius=4), CAM, "sRGB", "fp32", False)
    cache.put_image(big, np.zeros(5000, dtype=np.uint8))  # larger than the cache: not kept
    assert cache.image(big) is None and cache.nbytes == 2500

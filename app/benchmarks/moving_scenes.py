"""The moving scenes that the motion and kernel studies time: the demo's egg rocking about y,
and a screen-filling ellipsoid rocking the same way."""

from __future__ import annotations

from dataclasses import replace

from quadprobe.stimuli.geometry import make_surface
from quadprobe.stimuli.motion import Motion
from quadprobe.stimuli.scene import Scene, SceneSurface


def moving_scenes(scale: float, egg: Scene) -> dict[str, Scene]:
    """The two moving scenes at a resolution `scale` times 1920 px wide."""
    z = 2400.0 * scale
    rock = Motion((0.0, 1.0, 0.0), (0.0, 0.0, z), "sine", 20.0, 2.0)
    pose = [("z", 30.0), ("x", 10.0)]
    egg_q = make_surface("ellipsoid", semi_axes=[240.0 * scale, 180.0 * scale, 150.0 * scale],
                         rotate_deg=pose, translate=[0.0, 0.0, z])  # fmt: skip
    big = make_surface("ellipsoid", semi_axes=[1400.0 * scale, 900.0 * scale, 700.0 * scale],
                       rotate_deg=[("z", 30.0), ("x", 10.0)], translate=[0.0, 0.0, z])  # fmt: skip
    surface = egg.surfaces[0]
    return {
        "egg": replace(egg, surfaces=(replace(surface, quadric=egg_q, motion=rock),)),
        "screen-filling": replace(egg, id="big",
                                  surfaces=(SceneSurface(big, surface.material, motion=rock),)),
    }  # fmt: skip

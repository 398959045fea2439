"""The same ellipsoid for POV-Ray: a scene file matching quadprobe's camera, pose and light.

Used by `quadprobe bench --study startup` to time a one-image render from the command line
against POV-Ray's (Debian's `povray` package) on the same surface at the same resolution.
POV-Ray's frame is left-handed with x right, y up and z into the screen: quadprobe's eye frame.
Its camera at the eye with `direction <0, 0, z_p>`, `right <W, 0, 0>` and `up <0, H, 0>` puts
the image plane at z = z_p with one unit per pixel, as Eq. 5 does; the ellipsoid is the unit
sphere scaled by its semi-axes, then the pose's rotation (columns: the local axes in the eye
frame) and translation, as a POV-Ray `matrix` (rows: the images of the local axes, then the
centre). Shading: Lambert with an ambient term, the light at infinity in the scene's direction,
gamma 1 in the scene and sRGB in the file; the background is black so the bench can compare
the outline with quadprobe's hit mask.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.scene import Scene
from quadprobe.stimuli.shading import light_direction


def povray_binary() -> str | None:
    """Return the path of the povray program, or None when it is not installed."""
    return shutil.which("povray")


def ellipsoid_scene(scene: Scene, camera: Camera) -> str:
    """Return the POV-Ray scene of a one-ellipsoid quadprobe scene.

    Raises
    ------
    ValueError
        For a scene that is not one unclipped ellipsoid or sphere, or a camera whose optical
        axis is off the screen's centre (POV-Ray's camera would need a shear).
    """
    if len(scene.surfaces) != 1:
        raise ValueError(f"scene {scene.id!r} has {len(scene.surfaces)} surfaces, not one")
    surf = scene.surfaces[0]
    q = surf.quadric
    if q.kind not in ("ellipsoid", "sphere") or q.clip is not None:
        raise ValueError(f"scene {scene.id!r} is a {q.kind}, not an unclipped ellipsoid")
    if camera.eye_offset != (0.0, 0.0):
        raise ValueError("the POV-Ray comparison needs the eye on the screen's centre")
    axes = q.params["semi_axes_px"]
    assert isinstance(axes, list)
    a, b, c = (float(v) for v in (axes * 3 if len(axes) == 1 else axes))
    R = np.asarray(q.rotation, dtype=np.float64)
    rows = [R[:, k] for k in range(3)] + [np.asarray(q.center, dtype=np.float64)]
    matrix = ", ".join(f"{v:.17g}" for row in rows for v in row)
    light = light_direction(scene.light) * 1e9
    m = surf.material
    return "\n".join([
        "#version 3.7;",
        "global_settings { assumed_gamma 1.0 ambient_light rgb 1 }",
        "background { rgb 0 }",
        "camera { perspective location <0, 0, 0> "
        f"direction <0, 0, {camera.z_p:.17g}> right <{camera.width}, 0, 0> "
        f"up <0, {camera.height}, 0> }}",
        f"light_source {{ <{light[0]:.17g}, {light[1]:.17g}, {light[2]:.17g}> "
        f"rgb {scene.light.intensity:.17g} parallel point_at <0, 0, 0> }}",
        f"sphere {{ <0, 0, 0>, 1 scale <{a:.17g}, {b:.17g}, {c:.17g}> matrix <{matrix}>",
        f"  pigment {{ rgb {m.albedo:.17g} }}",
        f"  finish {{ ambient {scene.light.ambient:.17g} diffuse 1 specular 0 phong 0 }} }}",
        "",
    ])  # fmt: skip


def povray_command(scene_file: Path, png: Path, camera: Camera, binary: str) -> list[str]:
    """Return the command that renders scene_file to png at the camera's resolution."""
    return [
        binary, f"+I{scene_file}", f"+O{png}", f"+W{camera.width}", f"+H{camera.height}",
        "+FN8", "-D", "-V", "-GA", "-A", "File_Gamma=sRGB", "Output_Alpha=off",
    ]  # fmt: skip


def render_with_povray(scene: Scene, camera: Camera, folder: Path) -> Path:
    """Render the scene with POV-Ray into folder/povray.png; return the image's path."""
    binary = povray_binary()
    if binary is None:
        raise FileNotFoundError("povray is not installed (Debian: apt-get install povray)")
    folder.mkdir(parents=True, exist_ok=True)
    pov = folder / "scene.pov"
    pov.write_text(ellipsoid_scene(scene, camera))
    png = folder / "povray.png"
    subprocess.run(
        povray_command(pov, png, camera, binary), check=True, capture_output=True, timeout=600
    )
    return png

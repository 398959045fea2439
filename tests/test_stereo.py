"""Binocular geometry: each eye's rays against mpmath cast from that eye, and disparities.

Tolerances are the monocular engine's (tests/test_reference_truth.py, tests/test_gl.py): an
eye's view is the same robust kernel on a moved scene, so float64 normals stay within 1e-6
degrees and t within 1e-9 relative of the 60-digit truth, and float32 GLSL normals within 0.01
degrees of the float64 reference on ordinary scenes. Image positions are float64 projections of
float64 points: 1e-6 px is a million times the rounding of a 2000 px coordinate (2e-13 px).
"""

from __future__ import annotations

import math
import zlib
from pathlib import Path

import mpmath
import numpy as np
import pytest

from quadprobe.benchmarks.cases import LAB, TYPE_CASES, Case
from quadprobe.stimuli import truth
from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.comparison import normal_errors_deg
from quadprobe.stimuli.geometry import Clip, make_general
from quadprobe.stimuli.scene import Scene, SceneSurface
from quadprobe.stimuli.stereo import (
    EYES,
    disparity,
    eye_image_xy,
    eye_screen,
    eye_view,
    half_interocular_px,
    translated,
)
from quadprobe.stimuli.tracer import SceneTracer, render_gbuffer

NORMAL_TOL_DEG = 1e-6
T_REL_TOL = 1e-9
#: 6.3 cm is 229.5 px on the lab display (1920 px across 52.7 cm), so e = 114.8 px
HALF = half_interocular_px(6.3, LAB, (52.7, 29.6))


def _scene(case: Case) -> Scene:
    return Scene(case.name, (SceneSurface(case.quadric()),))


def test_half_interocular_distance_in_pixels() -> None:
    assert pytest.approx(6.3 * 1920 / (2 * 52.7), rel=1e-15) == HALF


@pytest.mark.parametrize("eye", EYES)
@pytest.mark.parametrize("case", TYPE_CASES, ids=lambda c: c.name)
def test_each_eye_matches_mpmath_cast_from_that_eye(case: Case, eye: str) -> None:
    """The engine on the eye's view against the truth's ray from E through the same pixel."""
    view = eye_view(_scene(case), case.camera, eye, HALF)  # type: ignore[arg-type]
    rng = np.random.default_rng(zlib.crc32(f"{case.name}-{eye}".encode()))
    g = render_gbuffer(view.scene, view.camera)
    from quadprobe.benchmarks.cases import sample_gbuffer_pixels

    px, py = sample_gbuffer_pixels(g, rng, 30, 20, 8)
    hits = SceneTracer(view.scene, view.camera).trace(px, py, shading=False)
    ts = case.truth()
    ex = float(view.position[0])
    compared = 0
    for m in range(len(px)):
        th = truth.hit(ts, case.camera, px[m], py[m], eye_x=ex)
        if (th is not None) != (hits.surface[m] >= 0):
            assert truth.near_edge(ts, case.camera, px[m], py[m], eye_x=ex), (px[m], py[m])
            continue
        if th is None or np.isnan(th.normal[0]):
            continue
        compared += 1
        n = np.array([hits.normal[i][m] for i in range(3)])
        assert truth.angle_deg(n, th.normal) <= NORMAL_TOL_DEG
        assert truth.relative_error(hits.t[m], th.t) <= T_REL_TOL
        d = np.array([hits.direction[i][m] for i in range(3)])
        point = view.to_cyclopean(hits.t[m] * d)  # back in the cyclopean frame
        for k in range(3):
            assert abs(point[k] - float(th.point[k])) <= 1e-9 * max(1.0, abs(float(th.point[k])))
    assert compared >= 20


def test_an_eye_is_not_the_cyclopean_view() -> None:
    """The check above can fail: the eyes' images differ from the cyclopean one and each other."""
    case = TYPE_CASES[1]
    mono = render_gbuffer(_scene(case), case.camera)
    left, right = (eye_view(_scene(case), case.camera, e, HALF) for e in EYES)
    gl, gr = render_gbuffer(left.scene, left.camera), render_gbuffer(right.scene, right.camera)
    assert gl.window != mono.window != gr.window
    # a surface 2400 px away and a screen at 2077 px: the left eye sees it to the left
    assert gl.window[0] < mono.window[0] < gr.window[0]


def test_eye_gbuffer_points_are_cyclopean_and_t_is_along_the_eyes_ray() -> None:
    case = TYPE_CASES[0]
    view = eye_view(_scene(case), case.camera, "right", HALF)
    g = view.gbuffer_in_cyclopean_frame(render_gbuffer(view.scene, view.camera))
    j, i = np.argwhere(g.hit)[len(np.argwhere(g.hit)) // 2]
    i_lo, _, j_lo, _ = g.window
    ii, jj = i + i_lo, j + j_lo
    th = truth.hit(case.truth(), case.camera, ii + 0.5, jj + 0.5, eye_x=HALF)
    assert th is not None
    np.testing.assert_allclose(g.point[j, i], [float(v) for v in th.point], rtol=1e-12)
    assert truth.relative_error(g.t[j, i], th.t) <= T_REL_TOL


def test_moving_a_general_quadric_moves_its_eye_frame_clip() -> None:
    q = make_general(
        {"a11": 1.0, "a22": 1.0, "a33": 1.0, "a12": 0.0, "a13": 0.0, "a23": 0.0,
         "a14": 0.0, "a24": 0.0, "a34": -2400.0, "a44": 2400.0**2 - 100.0**2},
        {"x": (-50.0, 80.0)},
    )  # fmt: skip
    assert q.clip is not None and q.clip.frame == "eye"
    moved = translated(q, np.array([7.0, 0.0, 0.0]))
    assert isinstance(moved.clip, Clip)
    np.testing.assert_array_equal(moved.clip.lo[0], -43.0)
    np.testing.assert_array_equal(moved.clip.hi[0], 87.0)
    assert moved.clip.lo[1] == -math.inf and moved.clip.hi[2] == math.inf
    np.testing.assert_array_equal(moved.center, q.center + np.array([7.0, 0.0, 0.0]))


def test_disparity_of_points_against_mpmath_projections() -> None:
    mp = mpmath.MPContext()
    mp.dps = 40
    cx, cy = LAB.axis_px
    rng = np.random.default_rng(7)
    for _ in range(50):
        p = np.array([rng.uniform(-400, 400), rng.uniform(-300, 300), rng.uniform(1500, 4000)])
        d = disparity(p, LAB, HALF)
        for eye_sign, xy in ((-1, d.left_xy), (1, d.right_xy)):
            ex = mp.mpf(eye_sign) * mp.mpf(HALF)
            X, Y, Z = (mp.mpf(float(v)) for v in p)
            s = mp.mpf(LAB.z_p) / Z  # the eye's ray to the point meets the screen at t = s
            x_img = mp.mpf(cx) + ex + s * (X - ex)
            y_img = mp.mpf(cy) - s * Y
            assert abs(float(x_img - mp.mpf(xy[0]))) <= 1e-6
            assert abs(float(y_img - mp.mpf(xy[1]))) <= 1e-6
        assert d.x_px == pytest.approx(d.right_xy[0] - d.left_xy[0], abs=1e-9)
        assert abs(d.y_px) <= 1e-9  # parallel eyes on a horizontal baseline: none vertical


def test_disparity_signs_and_the_hand_derived_value() -> None:
    """Straight ahead at depth Z: x_right - x_left = 2e (1 - z_p / Z); zero on the screen."""
    zp = LAB.z_p
    for Z in (0.5 * zp, zp, 2.0 * zp, 10.0 * zp):
        d = disparity(np.array([0.0, 0.0, Z]), LAB, HALF)
        assert d.x_px == pytest.approx(2 * HALF * (1 - zp / Z), abs=1e-9)
    assert disparity(np.array([0.0, 0.0, 2 * zp]), LAB, HALF).x_px > 0  # behind: uncrossed
    assert disparity(np.array([0.0, 0.0, 0.5 * zp]), LAB, HALF).x_px < 0  # in front: crossed
    # in arcmin, straight ahead: 2 atan(e / Z) of vergence less 2 atan(e / z_p) at the screen
    Z = 2 * zp
    d = disparity(np.array([0.0, 0.0, Z]), LAB, HALF)
    expect = 2 * (math.atan(HALF / zp) - math.atan(HALF / Z)) * 60 * 180 / math.pi
    assert d.x_arcmin == pytest.approx(expect, rel=1e-12)
    # a point on the screen, anywhere: both eyes see it in one place, no disparity at all
    on = disparity(np.array([300.0, -200.0, zp]), LAB, HALF)
    assert max(abs(on.x_px), abs(on.x_arcmin), abs(on.y_arcmin)) <= 1e-9
    # a point above and to the side has a vertical disparity (the nearer eye sees it larger)
    d = disparity(np.array([500.0, 300.0, 1200.0]), LAB, HALF)
    assert d.y_px == pytest.approx(0.0, abs=1e-9)  # on a fronto-parallel screen: none in px
    assert d.y_arcmin != 0.0  # but the eyes see the image at different elevations


def test_half_screen_modes_give_each_eye_half_the_display() -> None:
    assert (eye_screen(LAB, "side_by_side").width, eye_screen(LAB, "side_by_side").height) == (
        960,
        1080,
    )
    assert (eye_screen(LAB, "top_bottom").width, eye_screen(LAB, "top_bottom").height) == (
        1920,
        540,
    )
    assert eye_screen(LAB, "anaglyph") == LAB
    odd = Camera(1921, 1081, 2000.0)
    assert eye_screen(odd, "side_by_side_crossed").width == 960  # the last column stays blank


def test_eye_images_of_points_are_what_each_eyes_render_shows() -> None:
    """The projection used for probes agrees with the rays the renderer casts."""
    case = TYPE_CASES[0]
    for eye in EYES:
        view = eye_view(_scene(case), case.camera, eye, HALF)
        g = view.gbuffer_in_cyclopean_frame(render_gbuffer(view.scene, view.camera))
        j, i = np.argwhere(g.hit)[0]
        xy = eye_image_xy(g.point[j, i], case.camera, eye, HALF)
        i_lo, _, j_lo, _ = g.window
        np.testing.assert_allclose(xy, [i + i_lo + 0.5, j + j_lo + 0.5], atol=1e-6)


@pytest.mark.gl
@pytest.mark.parametrize("case", TYPE_CASES, ids=lambda c: c.name)
def test_glsl_eye_images_meet_the_monocular_bounds(case: Case) -> None:
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.renderer import GLRenderer

    context = headless_context()
    try:
        gl = GLRenderer(context.ctx)
        for eye in EYES:
            view = eye_view(_scene(case), case.camera, eye, HALF)
            ref = render_gbuffer(view.scene, view.camera)
            got64 = gl.gbuffer(view.scene, view.camera, precision="fp64")
            assert normal_errors_deg(got64, ref).max() <= NORMAL_TOL_DEG
            got32 = gl.gbuffer(view.scene, view.camera, precision="fp32")
            assert normal_errors_deg(got32, ref).max() <= 0.01
    finally:
        context.release()


# -- composition ----------------------------------------------------------------------------


def _naive(mode: str, left, right, w: int, h: int, first: str, fill: int) -> list[list[int]]:
    """The display frame pixel by pixel, as each mode's definition says (the test's oracle)."""
    a, b = (left, right) if first == "left" else (right, left)
    out = [[fill] * w for _ in range(h)]
    for y in range(h):
        for x in range(w):
            if mode in ("side_by_side", "side_by_side_crossed"):
                lhs, rhs = (left, right) if mode == "side_by_side" else (right, left)
                half = w // 2
                if x < half:
                    out[y][x] = int(lhs[y][x])
                elif x < 2 * half:
                    out[y][x] = int(rhs[y][x - half])
            elif mode == "top_bottom":
                half = h // 2
                if y < half:
                    out[y][x] = int(a[y][x])
                elif y < 2 * half:
                    out[y][x] = int(b[y - half][x])
            elif mode == "interleaved_rows":
                out[y][x] = int((a if y % 2 == 0 else b)[y][x])
            else:
                out[y][x] = int((a if x % 2 == 0 else b)[y][x])
    return out


#: side by side: the mode itself says which half shows which eye (`first` is not used)
COMPOSED = [("side_by_side", "left"), ("side_by_side_crossed", "left")] + [
    (m, f)
    for m in ("top_bottom", "interleaved_rows", "interleaved_columns")
    for f in ("left", "right")
]


@pytest.mark.parametrize("size", [(8, 6), (7, 5)])
@pytest.mark.parametrize(("mode", "first"), COMPOSED)
def test_every_mode_composes_pixel_for_pixel(mode: str, size: tuple[int, int], first: str) -> None:
    from quadprobe.stimuli.stereo import compose

    w, h = size
    screen = eye_screen(Camera(w, h, 100.0), mode)
    rng = np.random.default_rng(zlib.crc32(f"{mode}{w}{first}".encode()))
    left = rng.integers(1, 128, (screen.height, screen.width), dtype=np.uint8)
    right = rng.integers(128, 255, (screen.height, screen.width), dtype=np.uint8)
    got = compose(left, right, mode, (w, h), first=first, fill=0)  # type: ignore[arg-type]
    assert got.tolist() == _naive(mode, left.tolist(), right.tolist(), w, h, first, 0)


def test_composition_refuses_what_has_no_single_frame_or_the_wrong_size() -> None:
    from quadprobe.stimuli.stereo import compose

    img = np.zeros((6, 4), dtype=np.uint8)
    for mode in ("frame_sequential", "two_windows"):
        with pytest.raises(ValueError, match="one eye at a time"):
            compose(img, img, mode, (8, 6))
    with pytest.raises(ValueError, match="luminance"):
        compose(img, img, "anaglyph", (8, 6))
    with pytest.raises(ValueError, match="not the 8 x 6"):
        compose(img, img, "interleaved_rows", (8, 6))
    with pytest.raises(ValueError, match="unknown stereo mode"):
        compose(img, img, "checkerboard", (8, 6))


@pytest.mark.parametrize("glasses", ["red_cyan", "red_green", "red_blue"])
def test_anaglyph_puts_each_eye_in_its_channels_through_their_calibrations(glasses: str) -> None:
    from quadprobe.stimuli.colour import DisplayEncoding
    from quadprobe.stimuli.stereo import anaglyph

    rng = np.random.default_rng(3)
    left, right = rng.random((5, 7)), rng.random((5, 7))
    gains = (0.9, 0.6, 0.75)
    enc = (DisplayEncoding("sRGB"), DisplayEncoding("gamma", gamma=2.4), DisplayEncoding("BT.1886"))
    out = anaglyph(left, right, glasses, gains, enc)
    channels = {"red_cyan": (1, 2), "red_green": (1,), "red_blue": (2,)}[glasses]
    from dataclasses import replace as with_gain

    for y in range(5):
        for x in range(7):
            red = with_gain(enc[0], gain=0.9).shader_code(np.array([left[y, x]]))[0]
            assert out[y, x, 0] == red
            # the gain is in the channel's LUT: within the LUT's 0.05 code of encoding gain x L
            assert abs(red - enc[0].encode(np.array([left[y, x] * 0.9]))[0] * 255) < 0.55
            for c in (1, 2):
                g = with_gain(enc[c], gain=gains[c])
                want = g.shader_code(np.array([right[y, x]]))[0] if c in channels else 0
                assert out[y, x, c] == want


# -- the experiment file and the command line -------------------------------------------------


def _stereo_demo(tmp_path, stereo: str, name: str = "stereo.yaml"):
    """The demo with a stereo display (its probes move to the eye screen's half if needed)."""
    from tests.cli_run import DEMO, with_stereo

    path = tmp_path / name
    path.write_text(with_stereo(DEMO.read_text(), stereo))
    return path


def test_quad_buffering_is_a_frame_sequential_option(tmp_path) -> None:
    from quadprobe.config import build_experiment
    from tests.cli_run import run

    exp, _ = build_experiment(
        _stereo_demo(tmp_path, "{mode: frame_sequential, quad_buffer: never}")
    )
    assert exp.display.stereo.quad_buffer == "never"
    assert exp.fingerprint["display.stereo.quad_buffer"] == "never"
    auto, _ = build_experiment(_stereo_demo(tmp_path, "{mode: frame_sequential}", "a.yaml"))
    assert auto.display.stereo.quad_buffer == "auto"
    assert "display.stereo.quad_buffer" not in auto.fingerprint  # stereo sessions before it resume
    code, _, err = run(
        "validate", str(_stereo_demo(tmp_path, "{mode: top_bottom, quad_buffer: auto}"))
    )
    assert code == 2 and "quad_buffer applies to mode frame_sequential, not top_bottom" in err


def test_validation_of_the_stereo_section(tmp_path) -> None:
    from tests.cli_run import run

    code, out, err = run("validate", str(_stereo_demo(tmp_path, "{mode: anaglyph}")))
    assert code == 0, err
    assert (
        "stereo anaglyph: interocular 6.3 cm = 229.53 px; each eye's screen 1920 x 1080 px" in out
    )
    for stereo, message in [
        ("{mode: side_by_side, first: right}", "stereo.first: mode side_by_side decides"),
        ("{mode: top_bottom, anaglyph: {glasses: red_cyan}}", "stereo.anaglyph: an anaglyph section"),
        ("{mode: anaglyph, interocular_cm: 30}", "interocular_cm"),
        ("{mode: checkerboard}", "stereo.mode"),
        ("{mode: anaglyph, anaglyph: {calibration: {red: {eotf: lut, lut_csv: none.csv}}}}",
         "anaglyph.calibration.red.lut_csv: calibration table"),
    ]:  # fmt: skip
        code, _, err = run("validate", str(_stereo_demo(tmp_path, stereo, "bad.yaml")))
        assert code == 2 and message in err, (stereo, err)
    # a pixel probe beyond an eye's half of the display
    path = _stereo_demo(tmp_path, "{mode: side_by_side}")
    path.write_text(path.read_text().replace("pixel: [480, 540]", "pixel: [1500, 540]"))
    code, _, err = run("validate", str(path))
    assert code == 2 and "outside the 960 x 1080 screen of each eye" in err


def test_a_monocular_experiments_trial_inputs_are_as_before_stereo(tmp_path) -> None:
    """Sessions started before `display.stereo` existed still resume: no new key for them."""
    from quadprobe.config import build_experiment
    from tests.cli_run import DEMO

    exp, _ = build_experiment(DEMO, resolve=False)
    assert not any(k.startswith("display.stereo") for k in exp.fingerprint)
    assert not any(k.endswith("texture.seed") for k in exp.fingerprint)  # nor random dots
    st, _ = build_experiment(_stereo_demo(tmp_path, "{mode: anaglyph}"), resolve=False)
    assert st.fingerprint["display.stereo.mode"] == "anaglyph"


def test_render_each_eye_and_the_composed_frame(tmp_path) -> None:
    from PIL import Image

    from quadprobe.stimuli.stereo import compose
    from tests.cli_run import run

    exp_path = _stereo_demo(tmp_path, "{mode: side_by_side_crossed}")
    eyes = {}
    for eye in EYES:
        png, npz = tmp_path / f"{eye}.png", tmp_path / f"{eye}.npz"
        code, out, err = run("render", str(exp_path), "--scene", "egg", "--eye", eye,
                             "--png", str(png), "--gbuffer", str(npz))  # fmt: skip
        assert code == 0 and f"{eye} eye" in out, err
        eyes[eye] = np.asarray(Image.open(png))
        assert eyes[eye].shape == (1080, 960)
        # the G-buffer's points are cyclopean and on the egg, seen from that eye (mpmath)
        g = np.load(npz)
        egg = truth.truth_surface_from_spec("ellipsoid", [240, 180, 150], rotate_deg=[("z", 30), ("x", 10)],
                                            translate=[0, 0, 2400])  # fmt: skip
        screen = eye_screen(LAB, "side_by_side_crossed")
        hits = np.argwhere(g["hit"])
        for j, i in hits[:: max(1, len(hits) // 25)]:
            th = truth.hit(egg, screen, i + 0.5, j + 0.5, eye_x=(-1 if eye == "left" else 1) * HALF)
            assert th is not None
            np.testing.assert_allclose(g["point"][j, i], [float(v) for v in th.point], rtol=1e-9)
            assert truth.relative_error(g["t"][j, i], th.t) <= T_REL_TOL
    frame_png = tmp_path / "frame.png"
    code, out, err = run("render", str(exp_path), "--scene", "egg", "--png", str(frame_png))
    assert code == 0 and "side_by_side_crossed display frame" in out, err
    frame = np.asarray(Image.open(frame_png))
    expect = compose(eyes["left"], eyes["right"], "side_by_side_crossed", (1920, 1080))
    np.testing.assert_array_equal(frame, expect)
    assert not np.array_equal(eyes["left"], eyes["right"])  # the eyes' views differ


def test_render_refuses_what_a_stereo_scene_cannot_give(tmp_path) -> None:
    from tests.cli_run import DEMO, run

    code, _, err = run("render", str(DEMO), "--scene", "egg", "--eye", "left")
    assert code == 2 and "is monocular" in err
    seq = _stereo_demo(tmp_path, "{mode: frame_sequential}")
    code, _, err = run("render", str(seq), "--scene", "egg", "--png", str(tmp_path / "x.png"))
    assert code == 2 and "one eye at a time" in err and "--eye" in err
    code, _, err = run("render", str(seq), "--scene", "egg", "--gbuffer", str(tmp_path / "x.npz"))
    assert code == 2 and "one G-buffer per eye" in err


def test_probes_table_gains_each_eyes_image_and_the_disparities(tmp_path) -> None:
    import csv

    from quadprobe.config import build_experiment
    from quadprobe.probe_table import PROBE_COLUMNS, SHAPE_COLUMNS, STEREO_COLUMNS
    from tests.cli_run import DEMO, run

    path = _stereo_demo(tmp_path, "{mode: interleaved_rows, interocular_cm: 6.0}")
    out = tmp_path / "probes.csv"
    code, _, err = run("probes", str(path), "--out", str(out))
    assert code == 0, err
    with out.open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == [*PROBE_COLUMNS, *STEREO_COLUMNS, *SHAPE_COLUMNS]
    exp, _ = build_experiment(path)
    half = 6.0 * 1920 / (2 * 52.7)
    for r in rows:
        p = np.array([float(r[k]) for k in ("point_x", "point_y", "point_z")])
        d = disparity(p, exp.view_camera, half)
        assert float(r["disparity_x_px"]) == d.x_px and float(r["left_x_px"]) == d.left_xy[0]
        # the egg and the saddle lie behind the screen: uncrossed, positive
        assert float(r["disparity_x_px"]) > 0 and float(r["disparity_x_arcmin"]) > 0
    code, _, _ = run("probes", str(DEMO), "--out", str(out))
    with out.open() as f:
        assert code == 0 and next(csv.reader(f)) == [*PROBE_COLUMNS, *SHAPE_COLUMNS]  # monocular


def test_the_python_interface_draws_an_eye_and_refuses_a_missing_one(tmp_path) -> None:
    import quadprobe
    from tests.cli_run import DEMO

    exp = quadprobe.load_experiment(_stereo_demo(tmp_path, "{mode: two_windows}"))
    with pytest.raises(ValueError, match="pass eye='left' or eye='right'"):
        quadprobe.render(exp, "egg")
    g = quadprobe.render(exp, "egg", output="gbuffer", eye="right")
    view = eye_view(exp.scenes["egg"], exp.view_camera, "right", exp.display.stereo.half_px)
    ref = render_gbuffer(view.scene, view.camera)
    np.testing.assert_array_equal(g.t, ref.t)
    np.testing.assert_array_equal(g.point, ref.point + view.position)
    with pytest.raises(ValueError, match="is monocular"):
        quadprobe.render(quadprobe.load_experiment(DEMO), "egg", eye="left")


# -- what each eye sees, and comfort --------------------------------------------------------


def _segment_meets_sphere(a: np.ndarray, b: np.ndarray, centre: np.ndarray, r: float) -> bool:
    """Whether the open segment a-b passes within r of centre (the test's own geometry)."""
    d = b - a
    s = np.clip(np.dot(centre - a, d) / np.dot(d, d), 0.0, 1.0 - 1e-9)
    return bool(np.linalg.norm(a + s * d - centre) < r)


def test_a_point_one_eye_cannot_see_behind_a_nearer_surface() -> None:
    from quadprobe.stimuli.geometry import make_surface
    from quadprobe.stimuli.probes import resolve_pixel
    from quadprobe.stimuli.stereo import unseen_by_an_eye

    front_c, front_r = np.array([0.0, 0.0, 1500.0]), 60.0
    scene = Scene("s", (
        SceneSurface(make_surface("sphere", semi_axes=[front_r], translate=list(front_c))),
        SceneSurface(make_surface("sphere", semi_axes=[3000.0], translate=[0, 0, 8000])),
    ))  # fmt: skip
    tracer = SceneTracer(scene, LAB)
    verdicts = {"left": 0, "right": 0, "none": 0}
    for i in range(1000, 1160, 4):  # just right of the front sphere's image, on the back one
        p = resolve_pixel(tracer, i, 540)
        if p.surface != 1:
            continue
        why = unseen_by_an_eye(scene, LAB, HALF, p.point, p.normal)
        for eye, ex in (("left", -HALF), ("right", HALF)):
            blocked = _segment_meets_sphere(np.array([ex, 0.0, 0.0]), p.point, front_c, front_r)
            assert (f"hidden from the {eye} eye" in " ".join(why)) == blocked, (i, why)
            verdicts[eye] += blocked
        verdicts["none"] += not why
    # the right eye looks past the front sphere's right side; the left eye's view is cut off
    assert verdicts["left"] > 0 and verdicts["none"] > 0 and verdicts["right"] == 0


def test_a_surface_facing_away_from_one_eye_and_an_image_off_its_screen() -> None:
    from quadprobe.stimuli.geometry import make_surface
    from quadprobe.stimuli.probes import resolve_pixel
    from quadprobe.stimuli.stereo import unseen_by_an_eye

    # the left limb of a sphere: the cyclopean and left eyes see it, the right eye sees round
    # the other side of the rim
    scene = Scene(
        "s", (SceneSurface(make_surface("sphere", semi_axes=[200.0], translate=[0, 0, 2000])),)
    )
    tracer = SceneTracer(scene, LAB)
    row = render_gbuffer(scene, LAB).full("hit")[540]
    i = int(np.flatnonzero(row)[0])  # the leftmost pixel on the sphere
    p = resolve_pixel(tracer, i, 540)
    assert float(np.dot(p.normal, p.point - np.array([HALF, 0.0, 0.0]))) > 0  # away from R
    assert unseen_by_an_eye(scene, LAB, HALF, p.point, p.normal) == [
        "the right eye sees the other side of the surface there"
    ]
    centre = resolve_pixel(tracer, 960, 540)
    assert unseen_by_an_eye(scene, LAB, HALF, centre.point, centre.normal) == []
    # on the half screen of a side-by-side display, a point near its right edge and behind the
    # screen: the right eye's image lies further right, beyond the eye screen's 960 px
    half = eye_screen(LAB, "side_by_side")
    wall = Scene(
        "w", (SceneSurface(make_surface("sphere", semi_axes=[5000.0], translate=[0, 0, 9000])),)
    )
    q = resolve_pixel(SceneTracer(wall, half), 957, 540)
    assert disparity(q.point, half, HALF).right_xy[0] > 960
    why = unseen_by_an_eye(wall, half, HALF, q.point, q.normal)
    assert len(why) == 1 and why[0].startswith("the right eye's image of it")
    assert why[0].endswith("is off that eye's 960 x 1080 screen")


def test_validation_refuses_a_probe_one_eye_cannot_see_and_warns_of_strain(tmp_path) -> None:
    from tests.cli_run import run

    ok = _stereo_demo(tmp_path, "{mode: anaglyph}", "ok.yaml")
    code, out, err = run("validate", str(ok))
    # the egg lies within 1 degree of the screen; the saddle, slanted 60 degrees, reaches back
    # 230 px beyond the egg's depth, to 78.6 arcmin: a warning, not an error
    assert code == 0 and "warning: scene 'egg'" not in out, err
    assert "warning: scene 'saddle': horizontal disparities from -5.2 to 78.6 arcmin" in out
    # a probe near the egg's left rim: the right eye sees round the other side of it there
    # (slanted 83 degrees from the line of sight's axis towards the left: 88 degrees from the
    # cyclopean ray, and past 90 from the right eye's, 2.9 degrees further right)
    rim = ok.read_text().replace(
        "{id: B, scene: egg, normal: {slant_deg: 50, tilt_deg: 200}}",
        "{id: B, scene: egg, normal: {slant_deg: 83, tilt_deg: 180}}",
    )
    (tmp_path / "rim.yaml").write_text(rim)
    code, _, err = run("validate", str(tmp_path / "rim.yaml"))
    assert code == 2 and "probe 'B': the right eye sees the other side" in err, err
    # the egg 1000 px away, in front of the screen (z_p = 2077 px): crossed disparities of
    # several degrees
    near = ok.read_text().replace("translate_px: [0, 0, 2400]", "translate_px: [0, 0, 1000]", 1)
    (tmp_path / "near.yaml").write_text(near)
    code, out, err = run("validate", str(tmp_path / "near.yaml"))
    assert "warning: scene 'egg': horizontal disparities from" in out, (out, err)
    assert "beyond the 60 arcmin (one degree)" in out


@pytest.mark.gl
def test_preview_shows_each_eye_and_the_display_frame(tmp_path) -> None:
    import csv

    from PIL import Image

    from tests.cli_run import run

    path = _stereo_demo(tmp_path, "{mode: side_by_side}")
    out = tmp_path / "preview"
    code, text, err = run("preview", str(path), "--out", str(out))
    assert code == 0 and "(each eye, and the display frame)" in text, err
    with (out / "report.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["scene_id"], r["eye"]) for r in rows] == [
        ("egg", "left"),
        ("egg", "right"),
        ("saddle", "left"),
        ("saddle", "right"),
    ]
    assert all(float(r["normal_err_max_deg"]) <= 0.01 for r in rows)  # fp32's bound, per eye
    frame = np.asarray(Image.open(out / "egg.png").convert("L"))
    assert frame.shape == (1080, 1920)
    assert np.asarray(Image.open(out / "egg_left.png")).shape == (1080, 960, 3)  # marked probes
    # the frame's halves are the eyes' images as `render --eye` draws them
    for eye, half in (("left", frame[:, :960]), ("right", frame[:, 960:])):
        png = tmp_path / f"{eye}.png"
        code, _, err = run("render", str(path), "--scene", "egg", "--eye", eye, "--backend", "glsl",
                           "--png", str(png))  # fmt: skip
        assert code == 0, err
        np.testing.assert_array_equal(half, np.asarray(Image.open(png)))
    # one eye at a time: the eyes' images and no display frame
    seq = _stereo_demo(tmp_path, "{mode: frame_sequential}", "seq.yaml")
    code, _, err = run("preview", str(seq), "--out", str(tmp_path / "seq"))
    assert code == 0, err
    names = {p.name for p in (tmp_path / "seq").iterdir()}
    assert {
        "egg_left.png",
        "egg_right.png",
        "contact_sheet.png",
    } <= names and "egg.png" not in names


# -- sessions --------------------------------------------------------------------------------


def _stereo_window(exp):
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.session.windows import HeadlessWindow
    from quadprobe.stimuli.gl.context import headless_context

    context = headless_context()
    composer = FrameComposer(context.ctx, scenes=exp.scenes, camera=exp.camera, encoding=exp.encoding,
                             background_luminance=exp.display.background_luminance,
                             probe_luminance=1.0, dither=False, stereo=exp.display.stereo)  # fmt: skip
    return context, HeadlessWindow(60.0, composer=composer)


def _frame(window, exp) -> np.ndarray:
    w, h = exp.camera.width, exp.camera.height
    return np.frombuffer(window.read(), dtype=np.uint8).reshape(h, w)[::-1]


@pytest.mark.gl
@pytest.mark.parametrize(
    ("mode", "first"),
    [("side_by_side", "left"), ("side_by_side_crossed", "left"), ("top_bottom", "right"),
     ("interleaved_rows", "left"), ("interleaved_columns", "right")],
)  # fmt: skip
def test_the_session_window_composes_the_eyes_as_compose_does(
    tmp_path, mode: str, first: str
) -> None:
    """The GL compositor of the session window against `compose` (tested above pixel for
    pixel), from each eye's image as the GLSL kernel draws it."""
    from quadprobe.config import build_experiment
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.cache import RENDERS
    from quadprobe.stimuli.gl.precision import choose_precision
    from quadprobe.stimuli.gl.renderer import GLRenderer
    from quadprobe.stimuli.stereo import compose

    extra = "" if "side_by_side" in mode else f", first: {first}"
    exp, _ = build_experiment(_stereo_demo(tmp_path, f"{{mode: {mode}{extra}}}"))
    st = exp.display.stereo
    RENDERS.clear()  # the window renders each eye itself here (no QA ran)
    context, window = _stereo_window(exp)
    try:
        window.prepare("egg")
        window.draw(FrameSpec(scene_id="egg", phase="stimulus"))
        got = _frame(window, exp)
        eyes = []
        for eye in EYES:
            view = eye_view(exp.scenes["egg"], exp.view_camera, eye, st.half_px)
            precision, _ = choose_precision(view.scene, view.camera)
            eyes.append(GLRenderer(context.ctx).image(view.scene, view.camera, exp.encoding,
                                                      precision=precision).codes)  # fmt: skip
        fill = int(exp.encoding.shader_code(np.array([0.05]))[0])
        want = compose(eyes[0], eyes[1], mode, (1920, 1080), first=st.first, fill=fill)
        np.testing.assert_array_equal(got, want)
        assert window.stimulus_sources == {"egg/left": "rendered", "egg/right": "rendered"}
    finally:
        context.release()


def test_the_session_window_has_a_composition_for_every_composed_mode() -> None:
    from quadprobe.session.compositor import SESSION_STEREO_MODES
    from quadprobe.stimuli.stereo import COMPOSED_MODES

    assert set(SESSION_STEREO_MODES) == set(COMPOSED_MODES)


@pytest.mark.gl
@pytest.mark.parametrize(
    ("stereo", "size"),
    [("{mode: side_by_side}", (1920, 1080)), ("{mode: side_by_side_crossed}", (1921, 1081)),
     ("{mode: top_bottom, first: right}", (1921, 1081)),
     ("{mode: interleaved_rows, first: right}", (1920, 1080)),
     ("{mode: interleaved_columns}", (1920, 1080)),
     ("{mode: anaglyph, anaglyph: {glasses: red_blue}}", (1920, 1080))],
)  # fmt: skip
def test_a_static_stereo_frame_recomposes_its_marks_only_and_equals_the_whole_composition(
    tmp_path, stereo: str, size: tuple[int, int]
) -> None:
    """A gauge frame of a static scene starts from the scene's composed stimulus and recomposes
    only the rectangle of the marks drawn in the eyes' views. Each frame must still equal the
    composition of the eyes' views as drawn, marks included: `compose` of their code images,
    or for an anaglyph each channel's image in its channel (black where it carries no eye).
    The second frame's gauge is elsewhere, so the first frame's marks must be gone. An odd
    display leaves a column or a row to the background."""
    from quadprobe.config import build_experiment
    from quadprobe.session.gauge import GaugeSetting
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.cache import RENDERS
    from quadprobe.stimuli.stereo import compose

    path = _stereo_demo(tmp_path, stereo)
    path.write_text(path.read_text().replace("resolution_px: [1920, 1080]",
                                             f"resolution_px: [{size[0]}, {size[1]}]"))  # fmt: skip
    exp, resolved = build_experiment(path)
    st = exp.display.stereo
    probe = next(r for r in resolved if r.spec.id == "centre")
    point = tuple(float(v) for v in probe.point.point)
    RENDERS.clear()
    context, window = _stereo_window(exp)
    composer = window.composer
    w, h = size
    fill = int(exp.encoding.shader_code(np.array([0.05]))[0])
    try:
        window.prepare("egg")
        window.draw(FrameSpec(scene_id="egg", phase="stimulus"))
        with context.ctx:
            plain = np.frombuffer(window._target.read(components=3), np.uint8).reshape(h, w, 3)
        frames = []
        for setting in (GaugeSetting(40.0, 30.0), GaugeSetting(60.0, 250.0)):
            window.draw(FrameSpec(scene_id="egg", phase="gauge", probe_xy=(0.0, 0.0),
                                  probe_point=point, gauge_setting=setting,
                                  gauge_radius_px=40.0))  # fmt: skip
            with context.ctx:
                got = np.frombuffer(window._target.read(components=3), np.uint8).reshape(h, w, 3)
                ew, eh = composer.eye_size
                views = [np.frombuffer(fbo.read(components=1), np.uint8).reshape(eh, ew)[::-1]
                         for fbo in composer.eye_fbos]  # fmt: skip
            got = got[::-1]
            if st.mode == "anaglyph":
                want = np.stack([v * np.uint8(on) for v, on in zip(views, composer.channels, strict=True)],
                                axis=-1)  # fmt: skip
                np.testing.assert_array_equal(got, want)
            else:
                want = compose(views[0], views[1], st.mode, size, first=st.first, fill=fill)
                np.testing.assert_array_equal(got[..., 0], want)
            changed = np.any(got != plain[::-1], axis=-1)
            assert 100 < changed.sum() < 0.05 * w * h  # the marks, in both eyes' views
            frames.append(got)
        assert not np.array_equal(frames[0], frames[1])  # the gauge turned
        assert "egg" in composer.composed
    finally:
        context.release()


@pytest.mark.gl
@pytest.mark.parametrize(
    ("stereo", "size"),
    [("{mode: side_by_side}", (1920, 1080)), ("{mode: side_by_side_crossed}", (1921, 1081)),
     ("{mode: top_bottom}", (1921, 1081)), ("{mode: interleaved_rows}", (1920, 1080)),
     ("{mode: interleaved_columns, first: right}", (1920, 1080)),
     ("{mode: anaglyph, anaglyph: {glasses: red_blue}}", (1920, 1080))],
)  # fmt: skip
@pytest.mark.parametrize("anew", ["pose", "dots"])
def test_a_moving_stereo_frame_drawn_in_place_equals_the_composition_of_the_eyes_images(
    tmp_path, stereo: str, size: tuple[int, int], anew: str
) -> None:
    """A stereo frame whose images are new at every frame (the rocking egg's pose; random dots
    drawn anew at every frame) is drawn eye by eye straight on the display frame: each eye's
    image in its region, its rows or columns, or its colour channel, then its marks there. It
    must equal, pixel for pixel, the composition of the eyes' images drawn whole one by one
    with the same pose or dots and the same marks (`compose`; an anaglyph: each channel's image
    in its channel, black where it carries no eye), at two frames, with ordered dithering on
    (its pattern follows each eye image's own pixels, whatever its place)."""
    from dataclasses import replace

    from quadprobe.config import build_experiment
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.session.gauge import GaugeSetting
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.motion import Motion
    from quadprobe.stimuli.scene import Texture
    from quadprobe.stimuli.stereo import compose

    path = _stereo_demo(tmp_path, stereo)
    path.write_text(path.read_text().replace("resolution_px: [1920, 1080]",
                                             f"resolution_px: [{size[0]}, {size[1]}]"))  # fmt: skip
    exp, _ = build_experiment(path, resolve=False)
    st = exp.display.stereo
    egg = exp.scenes["egg"]
    rock = Motion((0.0, 1.0, 0.0), (0.0, 0.0, 2400.0), "sine", 20.0, 2.0)
    if anew == "pose":
        egg = replace(egg, surfaces=(replace(egg.surfaces[0], motion=rock),))
    else:
        dots = Texture(kind="random_dots", size_px=12.0, dot_radius_px=4.0, resample="frame")
        egg = replace(egg, surfaces=(replace(egg.surfaces[0], texture=dots),))
    p0 = np.array([60.0, 40.0, 2400.0 - 150.0])  # near the egg's front, in its reference pose
    context = headless_context()
    ctx = context.ctx
    w, h = size
    fill = int(exp.encoding.shader_code(np.array([0.05]))[0])
    try:
        composer = FrameComposer(ctx, scenes={"egg": egg}, camera=exp.camera,
                                 encoding=exp.encoding, background_luminance=0.05,
                                 probe_luminance=1.0, dither=True, stereo=st)  # fmt: skip
        with ctx:
            target = ctx.simple_framebuffer(size, components=4)
        composer.prepare("egg", *((None, 0.0) if anew == "pose" else ((3,), None)))
        for n, t in enumerate((0.3, 1.1)):
            seeds = None if anew == "pose" else (7 + n,)
            time_s = t if anew == "pose" else None
            if anew == "dots":
                t = 0.0  # the egg stays still
            point = tuple(float(v) for v in rock.move_points(p0, t))
            turned = tuple(float(v) for v in rock.move_vectors(np.array([0.3, 0.2, -0.93]), t))
            frame = FrameSpec(scene_id="egg", phase="gauge", probe_xy=(0.0, 0.0),
                              probe_radius_px=4.0, probe_point=point,
                              gauge_setting=GaugeSetting(30.0, 45.0), gauge_normal=turned,
                              gauge_radius_px=40.0, time_s=time_s, dot_seeds=seeds)  # fmt: skip
            redrawn = composer.redrawn
            composer.compose(frame, target)
            assert composer.redrawn == redrawn + 1
            assert composer.variants.get("egg") != (seeds, time_s)  # drawn in place, not there
            with ctx:
                got = np.frombuffer(target.read(components=3), np.uint8).reshape(h, w, 3)[::-1]
            # each eye's (channel's) image drawn whole, then its marks
            composer._prepare_variant("egg", seeds, time_s)
            views = []
            with ctx:
                for k in range(len(composer.units)):
                    composer._draw_unit(k, frame, composer.eye_fbos[k])
                    ew, eh = composer.eye_size
                    raw = composer.eye_fbos[k].read(components=1)
                    views.append(np.frombuffer(raw, np.uint8).reshape(eh, ew)[::-1])
            if st.mode == "anaglyph":
                want = np.stack([v * np.uint8(on) for v, on in
                                 zip(views, composer.channels, strict=True)], axis=-1)  # fmt: skip
                np.testing.assert_array_equal(got, want)
            else:
                want = compose(views[0], views[1], st.mode, size, first=st.first, fill=fill)
                np.testing.assert_array_equal(got[..., 0], want)
                assert np.array_equal(got[..., 0], got[..., 2])
            assert len(np.unique(want)) > 50  # shading, dithered, and the marks
    finally:
        context.release()


@pytest.mark.gl
@pytest.mark.parametrize("stereo", ["{mode: side_by_side}", "{mode: interleaved_rows}"])
def test_new_random_dots_reach_every_stereo_frame_that_shows_them(tmp_path, stereo: str) -> None:
    """Random dots drawn anew (a trial's pattern, or a frame's) are drawn into the eyes'
    stimuli, so the scene's composed stimulus no longer shows them: the frame that brings them
    is composed whole, the next one with the same dots from the stimulus composed again, and
    every frame equals `compose` of the eyes' views as drawn (dots and marks), through three
    patterns, one of them kept for two frames."""
    from dataclasses import replace

    from quadprobe.config import build_experiment
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.session.gauge import GaugeSetting
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.scene import Texture
    from quadprobe.stimuli.stereo import compose

    exp, resolved = build_experiment(_stereo_demo(tmp_path, stereo))
    st = exp.display.stereo
    egg = exp.scenes["egg"]
    dots = Texture(kind="random_dots", size_px=12.0, dot_radius_px=4.0, resample="trial")
    egg = replace(egg, surfaces=tuple(replace(sf, texture=dots) for sf in egg.surfaces))
    probe = next(r for r in resolved if r.spec.id == "centre")
    point = tuple(float(v) for v in probe.point.point)
    fill = int(exp.encoding.shader_code(np.array([0.05]))[0])
    context = headless_context()
    ctx = context.ctx
    try:
        composer = FrameComposer(ctx, scenes={"egg": egg}, camera=exp.camera,
                                 encoding=exp.encoding, background_luminance=0.05,
                                 probe_luminance=1.0, dither=False, stereo=st)  # fmt: skip
        with ctx:
            target = ctx.simple_framebuffer((1920, 1080), components=4)
        composer.prepare("egg", (1,))
        shown, fresh = [], []
        for n, seed in enumerate((1, 2, 2, 3)):
            frame = FrameSpec(scene_id="egg", phase="gauge", probe_xy=(0.0, 0.0),
                              probe_radius_px=4.0, probe_point=point,
                              gauge_setting=GaugeSetting(20.0 + 10 * n, 60.0 * n),
                              gauge_radius_px=40.0, dot_seeds=(seed,))  # fmt: skip
            composer.compose(frame, target)
            with ctx:
                got = np.frombuffer(target.read(components=1), np.uint8).reshape(1080, 1920)
                ew, eh = composer.eye_size
                views = [np.frombuffer(fbo.read(components=1), np.uint8).reshape(eh, ew)[::-1]
                         for fbo in composer.eye_fbos]  # fmt: skip
            want = compose(views[0], views[1], st.mode, (1920, 1080), first=st.first, fill=fill)
            np.testing.assert_array_equal(got[::-1], want)
            shown.append(got)
            fresh.append("egg" in composer._fresh)
        # each pattern differs from the one before it (not only the marks)
        for a, b in ((0, 1), (2, 3)):
            assert (shown[a] != shown[b]).sum() > 20000
        # composed again only for the second frame of a pattern (the first one of the trial's
        # was drawn by the preparation)
        assert fresh == [False, False, True, False]
    finally:
        context.release()


def test_a_frame_sequential_display_shows_the_eye_of_each_refresh() -> None:
    from quadprobe.session.windows import eye_of_refresh

    assert [eye_of_refresh(n, "left") for n in range(4)] == ["left", "right", "left", "right"]
    assert [eye_of_refresh(n, "right") for n in (0, 1, 7)] == ["right", "left", "left"]
    with pytest.raises(ValueError, match="counted from 0"):
        eye_of_refresh(-1, "left")


@pytest.mark.gl
@pytest.mark.parametrize(("mode", "first"), [("frame_sequential", "left"),
                                             ("frame_sequential", "right"),
                                             ("two_windows", "right")])  # fmt: skip
def test_one_eye_at_a_time_modes_show_each_eyes_own_image(tmp_path, mode: str, first: str) -> None:
    """Frame-sequential: refresh n shows the eye `first` on even refreshes, the whole display
    being that eye's image as the GLSL kernel draws it from that eye, and the probe where that
    eye sees it. Two windows: each window shows its eye's image at every frame."""
    from quadprobe.config import build_experiment
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.cache import RENDERS
    from quadprobe.stimuli.gl.precision import choose_precision
    from quadprobe.stimuli.gl.renderer import GLRenderer

    exp, resolved = build_experiment(_stereo_demo(tmp_path, f"{{mode: {mode}, first: {first}}}"))
    st = exp.display.stereo
    RENDERS.clear()
    want = {}
    context, window = _stereo_window(exp)
    try:
        for eye in EYES:
            view = eye_view(exp.scenes["egg"], exp.view_camera, eye, st.half_px)
            assert (view.camera.width, view.camera.height) == (1920, 1080)  # the whole display
            precision, _ = choose_precision(view.scene, view.camera)
            want[eye] = GLRenderer(context.ctx).image(view.scene, view.camera, exp.encoding,
                                                      precision=precision).codes  # fmt: skip
        window.prepare("egg")
        other = "left" if first == "right" else "right"
        probe = next(r for r in resolved if r.spec.id == "centre")
        point = tuple(float(v) for v in probe.point.point)
        d = disparity(probe.point.point, exp.view_camera, st.half_px)
        w, h = exp.camera.width, exp.camera.height
        for n in range(4):
            window.draw(FrameSpec(scene_id="egg", phase="stimulus"))
            if mode == "frame_sequential":
                eye = first if n % 2 == 0 else other
                assert window.last_eye == eye and window.last_refresh == n
                np.testing.assert_array_equal(_frame(window, exp), want[eye])
            else:
                assert window.last_eye is None
                for eye in EYES:
                    got = np.frombuffer(window.read(eye), dtype=np.uint8).reshape(h, w)[::-1]
                    np.testing.assert_array_equal(got, want[eye])
        # the probe dot at each eye's image of its point
        for eye, (x, y) in (("left", d.left_xy), ("right", d.right_xy)):
            while mode == "frame_sequential" and window.last_eye != eye:
                window.draw(FrameSpec(scene_id="egg", phase="blank"))
            window.draw(FrameSpec(scene_id="egg", phase="stimulus", probe_point=point,
                                  probe_xy=probe.point.image_xy, probe_radius_px=4))  # fmt: skip
            if mode == "frame_sequential":
                window.draw(FrameSpec(scene_id="egg", phase="stimulus", probe_point=point,
                                      probe_xy=probe.point.image_xy, probe_radius_px=4))  # fmt: skip
                assert window.last_eye == eye
                img = _frame(window, exp)
            else:
                img = np.frombuffer(window.read(eye), dtype=np.uint8).reshape(h, w)[::-1]
            assert img[int(y), int(x)] == 255
            ox = d.right_xy[0] if eye == "left" else d.left_xy[0]  # not where the other eye sees it
            assert img[int(y), int(ox)] != 255
    finally:
        context.release()


@pytest.mark.gl
def test_the_probe_and_the_gauge_are_drawn_where_each_eye_sees_them(tmp_path) -> None:
    from quadprobe.config import build_experiment
    from quadprobe.session.gauge import GaugeSetting
    from quadprobe.session.machine import FrameSpec

    exp, resolved = build_experiment(_stereo_demo(tmp_path, "{mode: side_by_side}"))
    st = exp.display.stereo
    probe = next(r for r in resolved if r.spec.id == "centre")
    point = tuple(float(v) for v in probe.point.point)
    d = disparity(probe.point.point, exp.view_camera, st.half_px)
    context, window = _stereo_window(exp)
    try:
        window.prepare("egg")
        window.draw(FrameSpec(scene_id="egg", phase="stimulus", probe_point=point,
                              probe_xy=probe.point.image_xy, probe_radius_px=4))  # fmt: skip
        frame = _frame(window, exp)
        (lx, ly), (rx, ry) = d.left_xy, d.right_xy
        assert frame[int(ly), int(lx)] == 255 and frame[int(ry), int(rx) + 960] == 255
        assert abs((rx - lx) - d.x_px) < 1e-9 and d.x_px > 10  # the dots sit 15 px apart in depth
        window.draw(FrameSpec(scene_id="egg", phase="gauge", probe_point=point, gauge_radius_px=30,
                              gauge_setting=GaugeSetting(0.0, 0.0),
                              gauge_circle=np.zeros((64, 2)), gauge_stick=np.zeros((2, 2))))  # fmt: skip
        frame = _frame(window, exp)
        for cx, cy in ((lx, ly), (rx + 960, ry)):  # a ring round each eye's image of the probe
            ring = frame[int(cy) - 33 : int(cy) + 34, int(cx) - 33 : int(cx) + 34]
            assert (ring == 255).sum() > 100
    finally:
        context.release()


def test_a_stereo_session_is_simulated_and_recorded(tmp_path) -> None:
    import json

    from quadprobe.session.recording import read_session
    from tests.cli_run import run

    path = _stereo_demo(tmp_path, "{mode: interleaved_rows}")
    code, _, err = run("simulate", str(path), "--participant", "S1", "--out-dir", str(tmp_path))
    assert code == 0, err
    rows = read_session(tmp_path / "sub-S1_ses-1_task-demo.csv")
    assert len(rows) == 14 and max(r.angular_error_deg for r in rows) < 1e-6
    entry = json.loads((tmp_path / "sub-S1_ses-1_task-demo.json").read_text())["starts"][-1]
    assert set(entry["stimulus_qa"]["scenes"]) == {
        "egg/left",
        "egg/right",
        "saddle/left",
        "saddle/right",
    }
    assert set(entry["stimuli_shown"].values()) == {"checked image"}
    code, _, err = run("simulate", str(_stereo_demo(tmp_path, "{mode: anaglyph}", "a.yaml")),
                       "--participant", "S3", "--out-dir", str(tmp_path / "a"))  # fmt: skip
    assert code == 0, err
    shown = json.loads((tmp_path / "a" / "sub-S3_ses-1_task-demo.json").read_text())["starts"][-1]
    assert shown["stimuli_shown"]["egg/right/green"] == "checked image"  # each channel's image


def test_a_frame_sequential_session_logs_the_eye_of_every_frame_and_resumes(tmp_path) -> None:
    """Every frame of the session is in the frame log, the eyes alternating with the refresh;
    each row's trial has its frames; a resume after a kill appends to the log (a torn last
    line saved and removed first) as start 2."""
    import csv
    import json

    from quadprobe.session.recording import FRAME_COLUMNS, read_session
    from tests.cli_run import run

    path = _stereo_demo(tmp_path, "{mode: frame_sequential, first: right}")
    out = tmp_path / "out"
    code, _, err = run("simulate", str(path), "--participant", "S1", "--out-dir", str(out))
    assert code == 0, err
    log = out / "sub-S1_ses-1_task-demo_frames.tsv"
    with log.open() as f:
        frames = list(csv.DictReader(f, delimiter="\t"))
    assert tuple(frames[0]) == FRAME_COLUMNS
    sidecar = json.loads((out / "sub-S1_ses-1_task-demo.json").read_text())
    assert len(frames) == sidecar["starts"][-1]["frames"]
    assert [int(r["frame"]) for r in frames] == list(range(len(frames)))
    for r in frames:
        assert r["eye"] == ("right" if int(r["refresh"]) % 2 == 0 else "left")
    rows = read_session(out / "sub-S1_ses-1_task-demo.csv")
    per_trial = {int(r["trial_index"]) for r in frames if r["trial_index"]}
    assert per_trial == {r.trial_index for r in rows}
    for r in rows:  # the stimulus frames of a trial begin at its recorded onset
        onset = min(float(f["flip_s"]) for f in frames
                    if f["trial_index"] == str(r.trial_index) and f["phase"] == "stimulus")  # fmt: skip
        assert onset == r.stimulus_onset_s
    # a kill: the last rows and a half-written frame line lost
    csv_path = out / "sub-S1_ses-1_task-demo.csv"
    lines = csv_path.read_bytes().splitlines(keepends=True)
    csv_path.write_bytes(b"".join(lines[:6]))
    log.write_bytes(log.read_bytes() + b"1\t99")
    code, _, err = run("simulate", str(path), "--participant", "S1", "--out-dir", str(out),
                       "--resume")  # fmt: skip
    assert code == 0, err
    torn = list(out.glob("sub-S1_ses-1_task-demo_frames.tsv.torn-*"))
    assert len(torn) == 1 and torn[0].read_bytes() == b"1\t99"
    with log.open() as f:
        again = list(csv.DictReader(f, delimiter="\t"))
    assert again[: len(frames)] == frames
    assert {r["start"] for r in again[len(frames) :]} == {"2"}
    assert (
        len(again) - len(frames)
        == json.loads((out / "sub-S1_ses-1_task-demo.json").read_text())["starts"][-1]["frames"]
    )


def test_a_stereo_sessions_rows_carry_each_eyes_image_and_resume_after_a_torn_write(
    tmp_path,
) -> None:
    """The trial CSV of a stereo session has the stereo layout; each row's eye images are the
    projections of its true point from each eye (float64, to 1e-6 px) and equal the probes
    table's; a row cut inside the stereo columns is repaired on resume, and a row whose stereo
    columns were edited is refused."""
    import csv

    from quadprobe.config import build_experiment
    from quadprobe.session.recording import read_on_disk
    from quadprobe.session.records import STEREO
    from tests.cli_run import run
    from tests.session_schema import assert_valid_session

    path = _stereo_demo(tmp_path, "{mode: side_by_side, interocular_cm: 6.5}")
    exp, _ = build_experiment(path)
    cam, e = exp.view_camera, exp.display.stereo.half_px
    out = tmp_path / "out"
    code, _, err = run("simulate", str(path), "--participant", "S1", "--out-dir", str(out))
    assert code == 0, err
    csv_path = out / "sub-S1_ses-1_task-demo.csv"
    assert_valid_session(csv_path, "stereo")
    rows = [r for _, r in read_on_disk(csv_path).records]
    assert len(rows) == 14
    code, _, err = run("probes", str(path), "--out", str(tmp_path / "probes.csv"))
    assert code == 0, err
    with (tmp_path / "probes.csv").open() as f:
        table = {r["probe_id"]: r for r in csv.DictReader(f)}
    cx, cy = cam.axis_px
    for r in rows:
        s = cam.z_p / r.true_point_z_px
        for ex, (x, y) in ((-e, (r.left_x_px, r.left_y_px)), (e, (r.right_x_px, r.right_y_px))):
            assert abs(cx + ex + s * (r.true_point_x_px - ex) - x) <= 1e-6
            assert abs(cy - s * r.true_point_y_px - y) <= 1e-6
        assert r.disparity_x_px == pytest.approx(r.right_x_px - r.left_x_px, abs=1e-9)
        for c in ("left_x_px", "right_y_px", "disparity_x_px", "disparity_x_arcmin"):
            assert getattr(r, c) == float(table[r.probe_id][c])
    # a crash while trial 9 was written, cut inside its stereo columns
    data = csv_path.read_bytes()
    lines = data.splitlines(keepends=True)
    keep = b"".join(lines[:10])
    cut = lines[10][: lines[10].rfind(b",", 0, lines[10].rfind(b",")) - 3]
    csv_path.write_bytes(keep + cut)
    code, out_text, err = run("simulate", str(path), "--participant", "S1", "--out-dir",
                              str(out), "--resume")  # fmt: skip
    assert code == 0, err
    assert "removed" in out_text + err
    on_disk = read_on_disk(csv_path)
    assert on_disk.layout is STEREO and len(on_disk.records) == 14
    # an edited stereo column: refused by name, nothing changed
    before = csv_path.read_bytes()
    text = before.decode().splitlines(keepends=True)
    cells = text[3].split(",")
    i = STEREO.columns.index("disparity_x_px")
    cells[i] = repr(float(cells[i]) + 0.5)
    csv_path.write_text("".join(text[:3]) + ",".join(cells) + "".join(text[4:]))
    edited = csv_path.read_bytes()
    code, _, err = run("simulate", str(path), "--participant", "S1", "--out-dir", str(out),
                       "--resume")  # fmt: skip
    assert code == 2 and ":4: probe" in err and "disparity_x_px" in err, err
    assert csv_path.read_bytes() == edited


def test_stereo_yaml_is_simulated_and_analysed_in_the_cyclopean_view(tmp_path) -> None:
    """The analysis relates probes to the view they are given in (an eye's half screen here):
    every grid probe takes part in the reconstruction, which exact settings make exact."""
    from tests.cli_run import run

    stereo = Path(__file__).resolve().parent.parent / "experiments" / "stereo.yaml"
    code, _, err = run(
        "simulate", str(stereo), "--participant", "SIM01", "--out-dir", str(tmp_path)
    )
    assert code == 0, err
    code, out, err = run("analyze", str(tmp_path / "sub-SIM01_ses-1_task-stereo.csv"),
                         "--out", str(tmp_path / "analysis"))  # fmt: skip
    assert code == 0, err
    assert "no reconstruction" not in out + err
    import csv

    with (tmp_path / "analysis" / "reconstruction.csv").open() as f:
        recs = {r["scene_id"]: r for r in csv.DictReader(f)}
    assert set(recs) == {"egg", "saddle"}
    for r in recs.values():
        assert int(r["n_probes"]) >= 20 and float(r["affine_r2"]) > 0.999


@pytest.mark.gl
@pytest.mark.parametrize("glasses", ["red_cyan", "red_blue"])
def test_the_session_window_draws_the_anaglyph_as_anaglyph_does(tmp_path, glasses: str) -> None:
    from quadprobe.config import build_experiment
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.cache import RENDERS
    from quadprobe.stimuli.gl.precision import choose_precision
    from quadprobe.stimuli.gl.renderer import GLRenderer
    from quadprobe.stimuli.stereo import anaglyph

    stereo = f"{{mode: anaglyph, anaglyph: {{glasses: {glasses}, gains: [0.9, 0.7, 0.8]}}}}"
    exp, _ = build_experiment(_stereo_demo(tmp_path, stereo))
    a = exp.display.stereo.anaglyph
    RENDERS.clear()
    context, window = _stereo_window(exp)
    try:
        window.prepare("egg")
        window.draw(FrameSpec(scene_id="egg", phase="stimulus"))
        with context.ctx:
            raw = window._target.read(components=3)
        got = np.frombuffer(raw, dtype=np.uint8).reshape(1080, 1920, 3)[::-1]
        lums = []
        for eye in EYES:
            view = eye_view(exp.scenes["egg"], exp.view_camera, eye, exp.display.stereo.half_px)
            precision, _ = choose_precision(view.scene, view.camera)
            g = GLRenderer(context.ctx).gbuffer(view.scene, view.camera, precision=precision)
            lums.append(g.full("luminance").astype(np.float64))
        want = anaglyph(lums[0], lums[1], a.glasses, a.gains, a.encodings)
        np.testing.assert_array_equal(got, want)
        assert got[..., 0].max() > 0 and (got[..., 1].max() > 0) == (glasses == "red_cyan")
    finally:
        context.release()

"""The random-dot texture: one dot per cubic cell at a hashed position, fixed on the surface.

The oracle is the definition written out with Python integers and floats: the 32-bit PCG3D
hash of the cell index (Jarzynski & Olano 2020, "Hash Functions for GPU Rendering", JCGT 9(3)),
its top 24 bits as the dot's position in the cell, a point on a dot when within the dot radius
of the centre of its own cell or a neighbouring one. Both kernels must give the same verdict
as the oracle; density by area is uniform in expectation, which a rendered sphere shows at
every slant.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from quadprobe.stimuli.scene import Texture
from quadprobe.stimuli.shading import DOT_CELL_PERIOD, random_dot_offsets, texture_albedo

M32 = 0xFFFFFFFF


def _pcg3d(x: int, y: int, z: int) -> tuple[int, int, int]:
    x, y, z = ((v * 1664525 + 1013904223) & M32 for v in (x, y, z))
    x = (x + y * z) & M32
    y = (y + z * x) & M32
    z = (z + x * y) & M32
    x, y, z = x ^ (x >> 16), y ^ (y >> 16), z ^ (z >> 16)
    x = (x + y * z) & M32
    y = (y + z * x) & M32
    z = (z + x * y) & M32
    return x, y, z


def _offset(
    cell: tuple[int, int, int], seed: int, ticks: int | None = None
) -> tuple[float, float, float]:
    cx, cy, cz = (int(c) % int(DOT_CELL_PERIOD) for c in cell)
    if ticks is not None:  # a dot with a lifetime: its cell's phase, its generation, its seed
        p = (seed * 2891336453) & M32
        phase = _pcg3d(cx ^ p, cy, cz ^ p)[0] >> 16
        generation = ((ticks + phase) & M32) >> 16
        seed = seed ^ ((generation * 2654435769) & M32)
    h = _pcg3d(cx ^ seed, cy ^ ((seed * 747796405) & M32), cz)
    return tuple((v >> 8) * 2.0**-24 for v in h)  # type: ignore[return-value]


def _on_a_dot(p: tuple[float, float, float], size: float, radius: float, seed: int) -> bool:
    base = [math.floor(c / size) for c in p]
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                cell = (base[0] + dx, base[1] + dy, base[2] + dz)
                u = _offset(cell, seed)
                centre = [(cell[k] + u[k]) * size for k in range(3)]
                if sum((p[k] - centre[k]) ** 2 for k in range(3)) <= radius * radius:
                    return True
    return False


def test_the_hash_and_the_offsets_are_the_definitions() -> None:
    cells = np.array([[0, 0, 0], [1, 2, 3], [-5, 7, 123456], [16777215, -1, 42]], dtype=np.float64)
    for seed in (0, 1, 2**32 - 1):
        got = random_dot_offsets(cells, seed)
        for row, cell in zip(got, cells.astype(int).tolist(), strict=True):
            assert tuple(row) == _offset(tuple(cell), seed)
    # offsets lie in [0, 1) and differ between seeds
    assert not np.array_equal(random_dot_offsets(cells, 0), random_dot_offsets(cells, 1))


@pytest.mark.parametrize("seed", [0, 7, 4000000000])
def test_dots_are_where_the_definition_puts_them(seed: int) -> None:
    tex = Texture("random_dots", size_px=10.0, contrast=0.6, dot_radius_px=3.0, seed=seed)
    rng = np.random.default_rng(seed % 1000)
    pts = rng.uniform(-200.0, 200.0, (3000, 3))
    got = texture_albedo(tex, 0.8, pts)
    want = [0.8 * (1 - 0.6) if _on_a_dot(tuple(p), 10.0, 3.0, seed) else 0.8 for p in pts.tolist()]
    np.testing.assert_array_equal(got, want)
    assert 0.02 < np.mean(np.asarray(want) < 0.8) < 0.2  # some points are on dots, most not


def test_coverage_is_uniform_by_area_at_every_slant() -> None:
    """On a sphere the texture covers the same fraction of the surface facing the eye and at a
    60-70 degree slant (the image compresses the slanted part; the surface fraction is not)."""
    from quadprobe.stimuli.camera import Camera
    from quadprobe.stimuli.geometry import make_surface
    from quadprobe.stimuli.scene import Light, Scene, SceneSurface
    from quadprobe.stimuli.tracer import render_gbuffer

    cam = Camera(1200, 1200, 2000.0)
    tex = Texture("random_dots", size_px=12.0, contrast=1.0, dot_radius_px=4.0, seed=3)
    surf = make_surface("sphere", semi_axes=[550.0], translate=[0, 0, 2400])
    scene = Scene(
        "s",
        (SceneSurface(surf, texture=tex),),
        light=Light(slant_deg=0.0, ambient=1.0, intensity=0.0),
    )
    g = render_gbuffer(scene, cam)
    on_dot = g.luminance < 0.5  # albedo 0.8 off a dot, 0 on one (contrast 1), ambient light only
    # a pixel subtends a solid angle z_p / |d|^3 and sees the surface at distance t |d| and at
    # view slant sigma: it stands for surface area z_p t^2 / (|d| cos sigma)
    d = np.where(g.hit[..., None], g.point / g.t[..., None], 1.0)
    norm = np.linalg.norm(d, axis=-1)
    cos = np.abs(np.sum(np.where(g.hit[..., None], g.normal, 0.0) * d, axis=-1)) / norm
    area = np.where(g.hit, np.nan_to_num(g.t) ** 2 / (norm * np.maximum(cos, 1e-12)), 0.0)
    front = g.hit & (g.slant_deg < 30)
    side = g.hit & (g.slant_deg > 60) & (g.slant_deg < 70)
    f_front = float(np.sum(area * on_dot * front) / np.sum(area * front))
    f_side = float(np.sum(area * on_dot * side) / np.sum(area * side))
    # a surface element lies on a dot when a centre lies within r of it: in expectation the
    # covered fraction is the spheres' volume fraction 4/3 pi r^3 / s^3 = 0.155, a little less
    # where neighbouring dots overlap; thousands of dots per band keep the sampling error to a
    # few per cent (measured here: 0.156 facing the eye, 0.150 at 60-70 degrees)
    volume_fraction = 4.0 / 3.0 * math.pi * 4.0**3 / 12.0**3
    assert abs(f_front / volume_fraction - 1) < 0.1, f_front
    assert abs(f_side / f_front - 1) < 0.1, (f_front, f_side)


def test_the_experiment_file_takes_random_dots_and_refuses_what_does_not_fit(tmp_path) -> None:
    from quadprobe.config import build_experiment
    from tests.cli_run import edited_demo, run

    path = edited_demo(tmp_path, "texture: {kind: checker, size_px: 40, contrast: 0.3}",
                       "texture: {kind: random_dots, size_px: 12, dot_radius_px: 4, seed: 9}")  # fmt: skip
    exp, _ = build_experiment(path)
    tex = exp.scenes["saddle"].surfaces[0].texture
    assert (tex.kind, tex.size_px, tex.dot_radius_px, tex.seed) == ("random_dots", 12.0, 4.0, 9)
    assert exp.fingerprint["scene saddle: surfaces[0].texture.seed"] == 9
    # a fixed pattern's fingerprint is what it was before resampling existed (old sessions resume)
    assert not any(k.endswith("texture.resample") for k in exp.fingerprint)
    resampled, _ = build_experiment(edited_demo(
        tmp_path, "texture: {kind: checker, size_px: 40, contrast: 0.3}",
        "texture: {kind: random_dots, size_px: 12, dot_radius_px: 4, seed: 9, resample: trial}",
    ))  # fmt: skip
    assert resampled.fingerprint["scene saddle: surfaces[0].texture.resample"] == "trial"
    assert resampled.scenes["saddle"].surfaces[0].texture.resample == "trial"
    for old, new, message in [
        ("texture: {kind: checker, size_px: 40, contrast: 0.3}",
         "texture: {kind: random_dots, size_px: 12, dot_radius_px: 7}", "more than half of size_px 12"),
        ("texture: {kind: checker, size_px: 40, contrast: 0.3}",
         "texture: {kind: checker, size_px: 40, seed: 3}", "seed applies to random_dots"),
        ("texture: {kind: checker, size_px: 40, contrast: 0.3}",
         "texture: {kind: random_dots, seed: -1}", "seed"),
        ("texture: {kind: checker, size_px: 40, contrast: 0.3}",
         "texture: {kind: dots, resample: frame}", "resample applies to random_dots"),
        ("texture: {kind: checker, size_px: 40, contrast: 0.3}",
         "texture: {kind: random_dots, resample: always}", "resample"),
    ]:  # fmt: skip
        code, _, err = run("validate", str(edited_demo(tmp_path, old, new)))
        assert code == 2 and message in err, err


def test_dots_with_a_lifetime_follow_the_definition_and_live_one_lifetime() -> None:
    """The offsets at a clock equal the definition written with Python integers; each cell's
    dot keeps its place for exactly one lifetime (65536 ticks), and between two clocks the share
    of cells whose dot moved is their distance in lifetimes (the phases spread evenly)."""
    cells = np.array([[0, 0, 0], [1, 2, 3], [-5, 7, 123456], [16777215, -1, 42]], dtype=np.float64)
    for seed, ticks in [(0, 0), (1, 65535), (2**32 - 1, 123456789), (9, 2**32 - 1)]:
        got = random_dot_offsets(cells, seed, ticks)
        for row, cell in zip(got, cells.astype(int).tolist(), strict=True):
            assert tuple(row) == _offset(tuple(cell), seed, ticks)
    rng = np.random.default_rng(4)
    many = rng.integers(-(10**6), 10**6, (20000, 3)).astype(np.float64)
    base = random_dot_offsets(many, 5, 0)
    for quarter in (1, 2, 3):  # a quarter, a half, three quarters of a lifetime later
        moved = np.any(random_dot_offsets(many, 5, quarter * 16384) != base, axis=-1)
        assert abs(moved.mean() - quarter / 4) < 0.015, moved.mean()  # 3 sigma of 20000 cells
    later = random_dot_offsets(many, 5, 65536)  # one lifetime on: every dot reborn once
    assert np.all(np.any(later != base, axis=-1))
    # a cell's dot moves at one tick a lifetime and holds between
    cell = np.array([[3.0, -4.0, 5.0]])
    places = [tuple(random_dot_offsets(cell, 5, t)[0]) for t in range(0, 3 * 65536, 512)]
    changes = sum(a != b for a, b in itertools.pairwise(places))
    assert changes == 3 or changes == 2  # 3 lifetimes: 2 or 3 rebirths, by the cell's phase
    tex = Texture("random_dots", seed=5, lifetime_s=0.25, clock_s=0.3)
    assert tex.dot_ticks() == math.floor(0.3 / 0.25 * 65536)
    assert Texture("random_dots", seed=5).dot_ticks() is None


@pytest.mark.gl
@pytest.mark.parametrize(("precision", "lifetime"), [("fp64", None), ("fp32", None),
                                                     ("fp32", 0.2)])  # fmt: skip
def test_the_glsl_kernel_draws_the_same_dots(precision: str, lifetime: float | None) -> None:
    """Every pixel's luminance agrees with the reference's, except where a dot's edge passes
    within rounding of the pixel centre (the two kernels' local coordinates differ by their
    precision's rounding: 1e-12 px in float64, 1e-4 px in float32 at 2400 px)."""
    from quadprobe.stimuli.camera import Camera
    from quadprobe.stimuli.geometry import make_surface
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.renderer import GLRenderer
    from quadprobe.stimuli.scene import Light, Scene, SceneSurface
    from quadprobe.stimuli.tracer import SceneTracer, render_gbuffer

    cam = Camera(640, 480, 1000.0)
    tex = Texture("random_dots", size_px=9.0, contrast=0.7, dot_radius_px=3.0, seed=11,
                  lifetime_s=lifetime, clock_s=0.0 if lifetime is None else 0.7)  # fmt: skip
    surf = make_surface("hyperbolic_paraboloid", semi_axes=[120.0, 120.0], depth_scale=90.0,
                        rotate_deg=[("x", -50.0)], translate=[0, 0, 1400],
                        clip={"u": (-150.0, 150.0), "v": (-150.0, 150.0)})  # fmt: skip
    scene = Scene("s", (SceneSurface(surf, texture=tex),), light=Light(ambient=1.0, intensity=0.0))
    ref = render_gbuffer(scene, cam)
    context = headless_context()
    try:
        got = GLRenderer(context.ctx).gbuffer(scene, cam, precision=precision)  # type: ignore[arg-type]
    finally:
        context.release()
    both = ref.hit & got.hit
    differ = both & (np.abs(got.luminance - ref.luminance) > 1e-6)
    assert both.sum() > 25000 and (ref.luminance[both] < 0.5).mean() > 0.05  # many dots drawn
    # a pixel may differ only if its local point lies within rounding of a dot's edge
    tol = 1e-9 if precision == "fp64" else 2e-3
    tracer = SceneTracer(scene, cam)
    jj, ii = np.nonzero(differ)
    i_lo, _, j_lo, _ = ref.window
    hits = tracer.trace(ii + i_lo + 0.5, jj + j_lo + 0.5, shading=False)
    local = np.stack(hits.local, axis=-1)
    for p in local:
        cell = p / 9.0
        base = np.floor(cell - 0.5)
        gap = min(
            abs(
                np.linalg.norm(
                    (cell - (base + c + random_dot_offsets(base + c, 11, tex.dot_ticks()))) * 9.0
                )
                - 3.0
            )
            for c in np.ndindex(2, 2, 2)
        )
        assert gap < tol, gap
    assert differ.sum() <= 0.002 * both.sum()


# -- resampling: a new pattern every trial or every frame ------------------------------------


def _blake_seed(*parts: int | None) -> int:
    """The rule written out: the first 4 bytes (little-endian) of BLAKE2b with an 8-byte digest
    of the decimal numbers joined by '/', an absent frame written as '-'."""
    import hashlib

    text = "/".join("-" if p is None else str(p) for p in parts)
    digest = hashlib.blake2b(text.encode("ascii"), digest_size=8).digest()
    return int.from_bytes(digest[:4], "little")


def test_resampled_seeds_follow_the_written_rule() -> None:
    from quadprobe.stimuli.scene import resampled_seed

    for seed, session_seed, trial, frame in [(0, 0, 0, None), (7, 2**63 - 1, 199, None),
                                             (2**32 - 1, -(2**63), 3, 0), (5, 11, 12, 999)]:  # fmt: skip
        assert resampled_seed(seed, session_seed, trial, frame) == _blake_seed(
            seed, session_seed, trial, frame
        )
    # the example of the README
    assert resampled_seed(7, 123, 4) == _blake_seed(7, 123, 4, None)
    # distinct trials and frames give distinct patterns (no collisions among these 10^4)
    seeds = {resampled_seed(3, 42, t, f) for t in range(100) for f in range(100)}
    assert len(seeds) == 10_000


def test_dot_seeds_resample_only_what_the_texture_asks_for() -> None:
    from quadprobe.stimuli.geometry import make_surface
    from quadprobe.stimuli.scene import (
        Scene,
        SceneSurface,
        dot_seeds,
        resample_kind,
        resampled_seed,
        with_dot_seeds,
    )

    q = make_surface("sphere", semi_axes=[100.0], translate=[0, 0, 2000])
    per_trial = SceneSurface(q, texture=Texture(kind="random_dots", seed=5, resample="trial"))
    per_frame = SceneSurface(q, texture=Texture(kind="random_dots", seed=9, resample="frame"))
    fixed = SceneSurface(q, texture=Texture(kind="random_dots", seed=2))
    plain = SceneSurface(q)
    assert resample_kind(Scene("a", (fixed, plain))) == "never"
    assert dot_seeds(Scene("a", (fixed, plain)), 1, 0, 0) is None
    assert resample_kind(Scene("b", (fixed, per_trial))) == "trial"
    scene = Scene("c", (per_trial, per_frame, fixed, plain))
    assert resample_kind(scene) == "frame"
    seeds = dot_seeds(scene, 77, 3, 12)
    assert seeds == (resampled_seed(5, 77, 3), resampled_seed(9, 77, 3, 12), 2, 0)
    assert dot_seeds(scene, 77, 3, 13)[0] == seeds[0]  # the trial's pattern holds for the trial
    assert dot_seeds(scene, 77, 3, 13)[1] != seeds[1]
    again = with_dot_seeds(scene, seeds)
    assert [s.texture.seed for s in again.surfaces] == list(seeds)
    assert [s.quadric for s in again.surfaces] == [s.quadric for s in scene.surfaces]
    with pytest.raises(ValueError, match="4 surfaces"):
        with_dot_seeds(scene, (1, 2))


def _resampling_demo(tmp_path, resample: str):
    from tests.cli_run import edited_demo

    return edited_demo(
        tmp_path, "texture: {kind: checker, size_px: 40, contrast: 0.3}",
        f"texture: {{kind: random_dots, size_px: 12, dot_radius_px: 4, seed: 9, resample: {resample}}}",
    )  # fmt: skip


@pytest.mark.parametrize("resample", ["trial", "frame"])
def test_a_session_asks_for_the_pattern_of_each_trial_or_frame(tmp_path, resample: str) -> None:
    """Every frame of the resampled scene carries the seeds the rule gives for its trial and
    its frame (counted from the trial's first stimulus frame); other scenes carry none."""
    from quadprobe.session.machine import Session
    from quadprobe.session.observer import ObserverDriver, SimulatedObserver, truths_of
    from quadprobe.session.recording import TrialWriter
    from quadprobe.session.runner import plan_session
    from quadprobe.session.windows import HeadlessWindow
    from quadprobe.stimuli.scene import dot_seeds

    plan = plan_session(_resampling_demo(tmp_path, resample), participant="R01", session=1,
                        out_dir=str(tmp_path))  # fmt: skip
    truths = truths_of(plan.probes)
    window = HeadlessWindow(60.0, source=ObserverDriver(SimulatedObserver(), truths))
    window.keep_frames = True
    with TrialWriter(plan.csv_path) as writer:
        Session(plan.exp, plan.probes, plan.trials, window, writer, participant="R01", session=1,
                config_sha256=plan.config_sha256, seed=plan.seed, task=plan.task).run()  # fmt: skip
    saddle = plan.exp.scenes["saddle"]
    by_trial: dict[int, list] = {}
    trial, previous = -1, None
    for f in window.frames:
        if f.phase == "blank" and previous != "blank":  # each trial begins with blank frames
            trial += 1
        previous = f.phase
        if f.scene_id is not None:
            by_trial.setdefault(trial, []).append(f)
    assert len(by_trial) == len(plan.trials)
    patterns = set()
    for t in plan.trials:
        frames = by_trial[t.index]
        if t.scene_id != "saddle":
            assert all(f.dot_seeds is None for f in frames)
            continue
        want = [dot_seeds(saddle, plan.seed, t.index, k if resample == "frame" else 0)
                for k in range(len(frames))]  # fmt: skip
        assert [f.dot_seeds for f in frames] == want
        patterns |= set(want)
    n_saddle = sum(len(by_trial[t.index]) for t in plan.trials if t.scene_id == "saddle")
    trials_saddle = sum(t.scene_id == "saddle" for t in plan.trials)
    assert len(patterns) == (n_saddle if resample == "frame" else trials_saddle)


@pytest.mark.gl
def test_the_window_draws_each_resampled_pattern_as_the_kernel_does(tmp_path) -> None:
    """A frame with seeds shows the scene drawn with those seeds, pixel for pixel; new seeds
    draw a new pattern; a frame equal to the last draws nothing. Dots drawn anew at every frame
    go straight on the frame, leaving the scene's stimulus as it was: preparing a pattern draws
    it there, once."""
    from quadprobe.config import build_experiment
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.scene import with_dot_seeds
    from tests.gl_frames import headless_window, kernel_image, shown

    exp, _ = build_experiment(_resampling_demo(tmp_path, "frame"))
    context = headless_context()
    try:
        composer, window = headless_window(context.ctx, exp)
        images = []
        for seeds in ((11,), (12,), (12,)):
            window.draw(FrameSpec(scene_id="saddle", phase="stimulus", dot_seeds=seeds))
            got = shown(window, exp)
            want = kernel_image(context.ctx, with_dot_seeds(exp.scenes["saddle"], seeds), exp)
            np.testing.assert_array_equal(got, want)
            images.append(got)
        assert (images[0] != images[1]).mean() > 0.01  # another pattern
        assert composer.redrawn == 2  # the repeated seeds drew nothing
        composer.prepare("saddle", (12,))
        composer.prepare("saddle", (12,))
        assert composer.redrawn == 3
        assert composer.source["saddle"] == "rendered, dots resampled"
    finally:
        context.release()


@pytest.mark.gl
def test_the_python_interface_draws_a_trials_pattern_again(tmp_path) -> None:
    """The README's recipe: the seeds of a trial from the sidecar's session seed, drawn by
    `quadprobe.render`, give the image the session window drew for that trial."""
    import json

    import quadprobe
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.scene import dot_seeds
    from tests.cli_run import run
    from tests.gl_frames import headless_window, shown

    path = _resampling_demo(tmp_path, "trial")
    code, _, err = run("simulate", str(path), "--participant", "R02", "--out-dir", str(tmp_path),
                       "--no-draw")  # fmt: skip
    assert code == 0, err
    session_seed = json.loads((tmp_path / "sub-R02_ses-1_task-demo.json").read_text())[
        "session_seed"
    ]
    exp = quadprobe.load_experiment(path)
    seeds = dot_seeds(exp.scenes["saddle"], session_seed, 3, 0)
    codes = quadprobe.render(exp, "saddle", backend="glsl", dot_seeds=seeds)
    assert (codes != quadprobe.render(exp, "saddle", backend="glsl")).mean() > 0.01
    context = headless_context()
    try:
        _, window = headless_window(context.ctx, exp)
        window.prepare("saddle", seeds)
        window.draw(FrameSpec(scene_id="saddle", phase="stimulus", dot_seeds=seeds))
        np.testing.assert_array_equal(shown(window, exp), codes)
    finally:
        context.release()


def test_the_experiment_file_takes_a_dot_lifetime(tmp_path) -> None:
    from quadprobe.config import build_experiment
    from tests.cli_run import DEMO, edited_demo, run

    old = "texture: {kind: checker, size_px: 40, contrast: 0.3}"
    exp, _ = build_experiment(edited_demo(tmp_path, old,
                                          "texture: {kind: random_dots, lifetime_s: 0.25}"))  # fmt: skip
    saddle = exp.scenes["saddle"]
    assert saddle.surfaces[0].texture.lifetime_s == 0.25 and saddle.animated
    assert not saddle.moving
    assert saddle.at(0.5).surfaces[0].texture.clock_s == 0.5
    assert exp.fingerprint["scene saddle: surfaces[0].texture.lifetime_s"] == 0.25
    static, _ = build_experiment(DEMO)
    assert not any(k.endswith("lifetime_s") for k in static.fingerprint)
    for new, message in [
        ("texture: {kind: dots, lifetime_s: 1}", "lifetime_s applies to random_dots"),
        ("texture: {kind: random_dots, lifetime_s: 1, resample: frame}",
         "a pattern drawn anew every frame has no lifetime"),
        ("texture: {kind: random_dots, lifetime_s: 0}", "lifetime_s"),
    ]:  # fmt: skip
        code, _, err = run("validate", str(edited_demo(tmp_path, old, new)))
        assert code == 2 and message in err, err


@pytest.mark.gl
def test_a_session_draws_aging_dots_at_every_frame(tmp_path) -> None:
    """A still surface whose dots have a lifetime is drawn at every frame, its dots aged to the
    frame's time: each frame the window shows is the kernel's image of the scene at that time."""
    import json

    from quadprobe.session.recording import read_on_disk
    from tests.cli_run import edited_demo, run

    path = edited_demo(tmp_path, "texture: {kind: checker, size_px: 40, contrast: 0.3}",
                       "texture: {kind: random_dots, size_px: 12, dot_radius_px: 4, "
                       "lifetime_s: 0.1}")  # fmt: skip
    out = tmp_path / "out"
    code, _, err = run("simulate", str(path), "--participant", "L01", "--out-dir", str(out))
    assert code == 0, err
    csv_path = out / "sub-L01_ses-1_task-demo.csv"
    on_disk = read_on_disk(csv_path)
    assert on_disk.layout is not None and on_disk.layout.name == "motion"
    rows = [r for _, r in on_disk.records]
    assert all((r.worst_frame_ms is not None) == (r.scene_id == "saddle") for r in rows)
    entry = json.loads(csv_path.with_suffix(".json").read_text())["starts"][-1]
    assert entry["stimuli_shown"]["saddle"] == "rendered, moving"

    from quadprobe.config import build_experiment
    from quadprobe.session.machine import FrameSpec
    from quadprobe.stimuli.gl.context import headless_context
    from tests.gl_frames import headless_window, kernel_image, shown

    exp, _ = build_experiment(path)
    context = headless_context()
    try:
        _, window = headless_window(context.ctx, exp)
        images = []
        for tau in (0.0, 0.05, 0.35):
            window.draw(FrameSpec(scene_id="saddle", phase="stimulus", time_s=tau))
            got = shown(window, exp)
            want = kernel_image(context.ctx, exp.scenes["saddle"].at(tau), exp)
            np.testing.assert_array_equal(got, want)
            images.append(got)
        assert (images[0] != images[1]).mean() > 0.001  # half a lifetime: half the dots moved
    finally:
        context.release()

"""`quadprobe analyze`: per-trial errors, summaries, reconstructions, plots (issue 6)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadprobe.analysis import (
    RECON_COLUMNS,
    REQUIRED,
    AnalysisError,
    analyze,
    circular_mean_deg,
    circular_sd_deg,
    integrate_depth,
    load_trials,
    log_depth_gradient,
    summarise,
    trial_errors,
    triangulate,
    wrap180,
)
from tests.cli_run import run

ROOT = Path(__file__).resolve().parents[1]
GRID = ROOT / "experiments" / "grid.yaml"
SHA = "cd" * 32


def _normal(slant: float, tilt: float) -> tuple[float, float, float]:
    """A unit normal with view slant/tilt for a ray along +z (the visible side faces -z)."""
    s, t = math.radians(slant), math.radians(tilt)
    return (math.sin(s) * math.cos(t), math.sin(s) * math.sin(t), -math.cos(s))


def _row(probe: str, true: tuple[float, float], resp: tuple[float, float], **kw) -> dict:
    tn, rn = _normal(*true), _normal(*resp)
    row = {
        "participant": "P1", "session": 1, "scene_id": "s", "probe_id": probe, "practice": False,
        "probe_x_px": 960.5, "probe_y_px": 540.5, "true_normal_x": tn[0], "true_normal_y": tn[1],
        "true_normal_z": tn[2], "true_slant_deg": true[0], "true_tilt_deg": true[1],
        "response_normal_x": rn[0], "response_normal_y": rn[1], "response_normal_z": rn[2],
        "response_slant_deg": resp[0], "response_tilt_deg": resp[1], "config_sha256": SHA,
    }  # fmt: skip
    row.update(kw)
    return row


def test_wrap180_is_half_open_at_minus_180() -> None:
    assert wrap180(-180.0) == 180.0
    assert wrap180(180.0) == 180.0
    assert wrap180(540.0) == 180.0
    assert wrap180(-190.0) == 170.0
    assert wrap180(359.0) == -1.0
    assert math.isnan(wrap180(float("nan")))


def test_circular_statistics_wrap_around_zero() -> None:
    # 350 and 10 degrees average to 0, not to the arithmetic 180
    assert circular_mean_deg([350.0, 10.0]) == pytest.approx(0.0, abs=1e-12)
    assert circular_mean_deg([170.0, -170.0]) == pytest.approx(180.0, abs=1e-12)
    # +-20 degrees: mean resultant length R = cos 20, circular SD = sqrt(-2 ln R)
    want = math.degrees(math.sqrt(-2.0 * math.log(math.cos(math.radians(20.0)))))
    assert circular_sd_deg([-20.0, 20.0]) == pytest.approx(want, rel=1e-12)
    assert circular_sd_deg([5.0, 5.0, 5.0]) == pytest.approx(0.0, abs=1e-6)
    assert math.isnan(circular_mean_deg([float("nan")]))


def test_summaries_of_a_hand_made_file_equal_hand_computed_values(tmp_path: Path) -> None:
    rows = [
        _row("a", (30.0, 350.0), (40.0, 10.0)),   # tilt error +20 across 0/360, slant +10
        _row("a", (30.0, 350.0), (20.0, 330.0)),  # tilt error -20, slant -10
        _row("b", (60.0, 90.0), (60.0, 90.0)),    # exact
        _row("b", (60.0, 90.0), (50.0, 90.0)),    # slant -10 in the tilt plane: 10 deg error
        _row("a", (30.0, 350.0), (80.0, 180.0), practice=True),  # practice: excluded
    ]  # fmt: skip
    path = tmp_path / "hand.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    trials = trial_errors(load_trials([path]))
    assert trials["tilt_error_deg"].tolist()[:4] == pytest.approx([20.0, -20.0, 0.0, 0.0])
    assert trials["slant_error_deg"].tolist()[:4] == pytest.approx([10.0, -10.0, 0.0, -10.0])
    assert trials["angular_error_deg"].iloc[2] == pytest.approx(0.0, abs=1e-6)
    assert trials["angular_error_deg"].iloc[3] == pytest.approx(10.0, abs=1e-9)
    # angle between (30, 350) and (40, 10) by the spherical law of cosines
    c = (math.cos(math.radians(30)) * math.cos(math.radians(40))
         + math.sin(math.radians(30)) * math.sin(math.radians(40)) * math.cos(math.radians(20)))  # fmt: skip
    assert trials["angular_error_deg"].iloc[0] == pytest.approx(
        math.degrees(math.acos(c)), abs=1e-9
    )
    s = summarise(trials).set_index(["level", "scene_id", "probe_id"])
    a = s.loc[("probe", "s", "a")]
    assert a["n"] == 2
    assert a["slant_error_mean_deg"] == pytest.approx(0.0, abs=1e-12)
    assert a["slant_error_sd_deg"] == pytest.approx(math.sqrt(200.0))  # sample SD of +-10
    assert a["tilt_error_mean_deg"] == pytest.approx(0.0, abs=1e-9)
    b = s.loc[("probe", "s", "b")]
    assert b["angular_error_mean_deg"] == pytest.approx(5.0, abs=1e-6)
    scene = s.loc[("scene", "s", "")]
    assert scene["n"] == 4
    # set against true slant over the 4 main trials: (30, 40), (30, 20), (60, 60), (60, 50)
    x, y = np.array([30, 30, 60, 60.0]), np.array([40, 20, 60, 50.0])
    assert scene["slant_r"] == pytest.approx(np.corrcoef(x, y)[0, 1], rel=1e-12)
    assert scene["slant_slope"] == pytest.approx(np.polyfit(x, y, 1)[0], rel=1e-12)


def test_bad_inputs_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(AnalysisError, match="no such file"):
        load_trials([tmp_path / "missing.csv"])
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(AnalysisError, match="not a quadprobe trial file: missing column"):
        load_trials([bad])
    code, _, err = run("analyze", str(bad), "--out", str(tmp_path / "out"))
    assert code == 2 and "missing column(s)" in err and "Traceback" not in err
    assert set(REQUIRED) >= {"probe_x_px", "response_normal_z"}


def test_integration_recovers_a_plane_exactly() -> None:
    # ln t = 0.001 X - 0.002 Y + c: the trapezoid rule is exact for linear fields
    gx, gy = np.meshgrid(np.arange(8) * 40.0 - 150, np.arange(7) * 35.0 - 100)
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    grad = np.tile([0.001, -0.002], (len(xy), 1))
    tri = triangulate(xy)
    L, resid = integrate_depth(xy, grad, tri)
    want = 0.001 * xy[:, 0] - 0.002 * xy[:, 1]
    assert np.allclose(L, want - want.mean(), atol=1e-12)
    assert np.all(resid < 1e-12)


def test_log_depth_gradient_of_a_plane_is_exact() -> None:
    # the plane z = 2000 + 0.5 x (eye frame): t(X) = 2000 / (z_p - 0.5 X) on the ray t (X, Y, z_p)
    zp = 1000.0
    n = np.array([0.5, 0.0, -1.0]) / math.sqrt(1.25)
    for X in (-200.0, 0.0, 300.0):
        g = log_depth_gradient(n[None, :], np.array([[X, 50.0]]), zp)[0]
        assert g[0] == pytest.approx(0.5 / (zp - 0.5 * X), rel=1e-12)  # d ln t / dX
        assert g[1] == pytest.approx(0.0, abs=1e-15)


def test_orthographic_reconstruction_integrates_depth_itself() -> None:
    """Exact settings on a sphere seen along parallel rays: the depth gradient -(n_x, n_y) / n_z
    integrates to the true relief z - mean z (slope 1) up to the trapezoid rule's error."""
    from quadprobe.analysis.reconstruction import reconstruct
    from quadprobe.stimuli.camera import Camera

    cam = Camera(800, 600, 1000.0, projection="orthographic")
    r, Z = 200.0, 3000.0
    gx, gy = np.meshgrid(np.arange(-150.0, 151.0, 25.0), np.arange(-150.0, 151.0, 25.0))
    keep = gx**2 + gy**2 <= 150.0**2
    x, y = gx[keep], gy[keep]
    z = Z - np.sqrt(r * r - x * x - y * y)
    n = np.column_stack([x, y, z - Z]) / r
    cx, cy = cam.axis_px
    rows = [
        {"participant": "P", "scene_id": "s", "probe_id": f"p{k}", "practice": False,
         "response_normal_x": n[k, 0], "response_normal_y": n[k, 1], "response_normal_z": n[k, 2],
         "true_normal_x": n[k, 0], "true_normal_y": n[k, 1], "true_normal_z": n[k, 2],
         "probe_x_px": cx + x[k], "probe_y_px": cy - y[k], "true_point_z_px": z[k]}
        for k in range(len(x))
    ]  # fmt: skip
    rec = reconstruct(pd.DataFrame(rows), cam)
    assert rec is not None and rec.n_dropped == 0
    order = [int(pid[1:]) for pid in rec.probe_ids]  # grouped by probe id, in text order
    np.testing.assert_allclose(rec.z_true, (z - z.mean())[order], rtol=1e-12)
    # trapezoid rule on a 25 px grid over a radius of 200 px: relief errors below 1 px
    assert np.max(np.abs(rec.z_perc - rec.z_true)) < 1.0
    assert abs(rec.slope - 1.0) < 0.02 and rec.r2 > 0.999
    # the perspective formula on the same settings would not give this relief
    persp = reconstruct(pd.DataFrame(rows), cam.with_projection("perspective"))
    assert persp is not None and np.max(np.abs(persp.z_perc - rec.z_true)) > 5.0


def _simulate(tmp_path: Path, participant: str, noise: float, gain: float, seed: int = 1) -> Path:
    code, _, err = run("simulate", str(GRID), "--participant", participant, "--noise-deg",
                       str(noise), "--slant-gain", str(gain), "--seed", str(seed), "--no-draw",
                       "--out-dir", str(tmp_path))  # fmt: skip
    assert code == 0, err
    return tmp_path / f"sub-{participant}_ses-1_task-grid.csv"


@pytest.fixture(scope="module")
def sessions(tmp_path_factory) -> tuple[Path, pd.DataFrame]:
    data = tmp_path_factory.mktemp("sessions")
    csvs = [_simulate(data, "EXACT", 0.0, 1.0), _simulate(data, "GAIN", 0.0, 0.7)]
    csvs += [_simulate(data, f"NOISE{int(n)}", n, 1.0, seed=7) for n in (4.0, 16.0)]
    out = data / "analysis"
    result = analyze(csvs, out)
    return out, result.reconstruction.set_index(["participant", "scene_id"])


def test_exact_settings_reconstruct_the_true_depth(sessions) -> None:
    _, recon = sessions
    for scene in ("egg", "saddle"):
        r = recon.loc[("EXACT", scene)]
        assert r["affine_r2"] >= 0.999, (scene, r["affine_r2"])
        # the trapezoid rule's error on a 50 px grid: measured slopes 1.062 (egg), 0.996
        # (saddle), falling to 1.004 and 1.000 at 12 px; within 10 % here
        assert abs(r["slope"] - 1.0) < 0.1


def test_a_slant_gain_below_one_flattens_the_reconstruction(sessions) -> None:
    _, recon = sessions
    for scene in ("egg", "saddle"):
        exact, flat = recon.loc[("EXACT", scene)], recon.loc[("GAIN", scene)]
        assert flat["slope"] < 1.0 and flat["slope"] < 0.8 * exact["slope"], scene
        assert flat["r2"] > 0.98  # a flatter surface, still the same shape


def test_noise_lowers_the_r2(sessions) -> None:
    _, recon = sessions
    for scene in ("egg", "saddle"):
        r2 = [recon.loc[(p, scene)]["affine_r2"] for p in ("EXACT", "NOISE4", "NOISE16")]
        assert r2[0] > r2[1] > r2[2], (scene, r2)


def test_analysis_writes_its_files(sessions) -> None:
    out, _recon = sessions
    for name in ("trials.csv", "summary.csv", "reconstruction.csv", "report.md", "slant.png",
                 "tilt_error_polar.png", "needles_egg.png", "needles_saddle.png",
                 "reconstruction_EXACT_egg.png", "reconstruction_GAIN_saddle.png"):  # fmt: skip
        assert (out / name).stat().st_size > 0, name
    assert list(pd.read_csv(out / "reconstruction.csv").columns) == RECON_COLUMNS
    report = (out / "report.md").read_text()
    assert "## Reconstruction" in report and "EXACT" in report
    summary = pd.read_csv(out / "summary.csv")
    assert set(summary["level"]) == {"probe", "scene", "participant", "participant_scene"}
    # exact settings: no error at all
    exact = summary[(summary["level"] == "participant") & (summary["participant"] == "EXACT")]
    assert exact["angular_error_mean_deg"].iloc[0] < 1e-6


def test_without_a_sidecar_the_summaries_still_come_and_the_rest_is_noted(tmp_path: Path) -> None:
    csv = _simulate(tmp_path, "LONE", 5.0, 1.0)
    csv.with_suffix(".json").unlink()
    code, _, err = run("analyze", str(csv), "--out", str(tmp_path / "a"))
    assert code == 0, err
    assert "no sidecar" in err and "--experiment" in err
    assert (tmp_path / "a" / "summary.csv").is_file()
    assert not list((tmp_path / "a").glob("reconstruction_*.png"))
    # given the experiment, the reconstruction comes back
    code, _out, err = run(
        "analyze", str(csv), "--out", str(tmp_path / "b"), "--experiment", str(GRID)
    )
    assert code == 0, err
    assert (tmp_path / "b" / "reconstruction_LONE_egg.png").is_file()


def test_files_without_true_points_are_summarised_and_the_reconstruction_noted(
    tmp_path: Path,
) -> None:
    csv = _simulate(tmp_path, "OLD", 5.0, 1.0)
    df = pd.read_csv(csv)
    df.drop(columns=["true_point_x_px", "true_point_y_px", "true_point_z_px"]).to_csv(
        csv, index=False
    )
    result = analyze([csv], tmp_path / "a")
    assert any("no true_point_z_px column" in n for n in result.notes)
    assert len(result.reconstruction) == 0
    assert (tmp_path / "a" / "needles_egg.png").is_file()  # the sidecar still gives the scene

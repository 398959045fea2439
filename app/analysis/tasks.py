"""Analysis of the tasks other than the gauge (`quadprobe.tasks`).

shape_index: the confusion matrix of true against chosen category per participant (main
trials), the proportion correct, each category's hit rate and Cohen's kappa; a plot of each
matrix (rows normalised, counts written in).

depth_pairs, per participant and scene: each choice is a comparison won by the point chosen as
closer. From them:

* the Bradley-Terry scale of closeness (`choix.ilsr_pairwise`, with a small L2 penalty so a
  perfectly consistent observer still has a finite scale), and its order;
* Thurstone's case V scale by least squares on the choice proportions (Mosteller 1951):
  s_i - s_j = Phi^-1(P(i closer than j)), proportions kept within [1/2n, 1 - 1/2n] (with
  few trials a pair, those bounds compress the scale: only its correlation with the true
  depth is reported);
* the intransitive (circular) triads of the majority choices: trace(W^3) / 3 for the matrix W
  of strict majorities;
* Kendall's tau of the Bradley-Terry scale with the true closeness (-z), and whether the order
  is the true one exactly;
* given gauge sessions of the same participant and the same scene (the same surfaces, light and
  view), the gauge reconstruction (`quadprobe.analysis.reconstruction`) after its affine
  correction, interpolated at the pair probes: Kendall's tau of the choices' scale with it,
  and of it with the truth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from quadprobe.analysis.plots import pyplot
from quadprobe.analysis.trials import (
    AnalysisError,
    Study,
    refuse_mixed_studies,
    register_sessions,
    study_of,
)
from quadprobe.markdown import cell_text, file_safe, markdown_table
from quadprobe.session.recording import RecordingError, read_on_disk
from quadprobe.session.verify import SessionFileError, check_session_file
from quadprobe.stimuli.curvature import CATEGORIES
from quadprobe.tasks import TASKS

FloatArray = NDArray[np.float64]

#: The L2 penalty of the Bradley-Terry fit (in units of the log-strength squared): enough to
#: keep a perfectly separated observer's scale finite, small against the data of any real pair.
BT_ALPHA = 0.01


def task_of(path: Path) -> str:
    """Return the task of a session CSV from its header ("gauge" for every gauge layout)."""
    try:
        with path.open("rb") as f:
            head = f.readline()
    except OSError as exc:
        raise AnalysisError(f"{path}: cannot read: {exc.strerror or exc}") from None
    cut = bool(head) and not head.endswith(b"\n")  # a header cut short while the file was made
    for task in TASKS.values():
        for lay in task.layouts:
            if head == lay.header or (cut and lay.header.startswith(head)):
                return task.name
    return "gauge"  # not a quadprobe file at all: the gauge reader says what is missing


def load_task_trials(paths: Sequence[Path], notes: list[str]) -> pd.DataFrame:
    """Return the rows of task session CSVs (each row validated by its record type), with a
    `source` column; refuse two files holding one session, and files without main trials."""
    frames = []
    seen: list[Path] = []
    sessions: dict[tuple[str, str, str], Path] = {}
    studies: list[tuple[Path, Study]] = []
    for path in paths:
        if not path.is_file():
            raise AnalysisError(f"{path}: no such file")
        if any(p.samefile(path) for p in seen):
            notes.append(f"{path} is given twice: its trials are counted once")
            continue
        seen.append(path)
        try:
            disk = read_on_disk(path)
        except RecordingError as exc:
            raise AnalysisError(str(exc)) from None
        if disk.records:  # the rows a resume would take, or the file refused as it would be
            try:
                checked = check_session_file(path)
            except SessionFileError as exc:
                raise AnalysisError(str(exc)) from None
            notes += checked.notes
            first = disk.records[0][1]
            study = study_of(first.experiment, checked.sidecar, first.config_sha256)
            studies.append((path, study))
        if not disk.records:
            cut = (
                " (its header is cut short: the session ended as it began)"
                if (disk.layout is None)
                else " (only its header)"
            )
            raise AnalysisError(f"{path}: holds no trials{cut}")
        df = pd.DataFrame([r.model_dump() for _, r in disk.records])
        register_sessions(df, path, sessions)
        df["source"] = str(path)
        frames.append(df)
    refuse_mixed_studies(studies)
    out = pd.concat(frames, ignore_index=True)
    if out["practice"].all():
        raise AnalysisError("every trial is a practice trial; nothing to analyse")
    return out


def _table(df: pd.DataFrame, cols: list[str]) -> list[str]:
    return markdown_table(cols, [[cell_text(r[c]) for c in cols] for _, r in df.iterrows()],
                          left_columns=1)  # fmt: skip


# -- shape categories ------------------------------------------------------------------------


def confusion(main: pd.DataFrame) -> pd.DataFrame:
    """Return the confusion counts of main trials: rows true category, columns chosen."""
    table = pd.crosstab(main["true_category"], main["response_category"])
    return table.reindex(index=list(CATEGORIES), columns=list(CATEGORIES), fill_value=0)


def cohen_kappa(table: pd.DataFrame) -> float:
    """Return Cohen's kappa of a square confusion table (NaN where chance agreement is 1)."""
    m = table.to_numpy(np.float64)
    n = m.sum()
    if n == 0:
        return math.nan
    po = np.trace(m) / n
    pe = float((m.sum(axis=1) @ m.sum(axis=0)) / n**2)
    return math.nan if pe >= 1.0 else float((po - pe) / (1.0 - pe))


def plot_confusion(table: pd.DataFrame, title: str, path: Path) -> None:
    """The confusion matrix, rows normalised (shade), counts written in each cell."""
    plt = pyplot()
    m = table.to_numpy(np.float64)
    rows = m.sum(axis=1, keepdims=True)
    p = np.divide(m, rows, out=np.zeros_like(m), where=rows > 0)
    fig, ax = plt.subplots(figsize=(5.2, 4.6))
    im = ax.imshow(p, cmap="Blues", vmin=0.0, vmax=1.0)
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            if rows[i, 0] > 0:
                ax.text(j, i, f"{int(m[i, j])}", ha="center", va="center",
                        color="white" if p[i, j] > 0.6 else "black", fontsize=10)  # fmt: skip
    ax.set_xticks(range(len(CATEGORIES)), CATEGORIES)
    ax.set_yticks(range(len(CATEGORIES)), CATEGORIES)
    ax.set_xlabel("chosen category")
    ax.set_ylabel("true category (engine)")
    ax.set_title(title)
    fig.colorbar(im, ax=ax, label="proportion of the row")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def analyze_shapes(
    trials: pd.DataFrame, out: Path, notes: list[str]
) -> tuple[list[Path], list[str]]:
    """Write the shape_index analysis; return the files and the console lines."""
    files: list[Path] = []
    lines: list[str] = []
    main = trials[~trials["practice"]]
    trials.drop(columns=["source"]).to_csv(out / "trials.csv", index=False)
    files.append(out / "trials.csv")
    rows, long = [], []
    report = ["# quadprobe analysis: shape categories", ""]
    for participant, g in main.groupby("participant", sort=True):
        table = confusion(g)
        for t in CATEGORIES:
            for c in CATEGORIES:
                long.append({"participant": participant, "true_category": t,
                             "response_category": c, "count": int(table.loc[t, c])})  # fmt: skip
        row: dict[str, Any] = {"participant": participant, "n_trials": len(g),
                               "proportion_correct": float(g["correct"].mean()),
                               "cohen_kappa": cohen_kappa(table)}  # fmt: skip
        for c in CATEGORIES:
            n = int(table.loc[c].sum())
            row[f"hit_rate_{c}"] = float(table.loc[c, c] / n) if n else math.nan
        rows.append(row)
        path = out / f"confusion_{file_safe(str(participant))}.png"
        plot_confusion(table, f"{participant}: {len(g)} trials, "
                       f"{row['proportion_correct']:.0%} correct", path)  # fmt: skip
        files.append(path)
        lines.append(f"{participant}: {len(g)} trials, {row['proportion_correct']:.1%} correct, "
                     f"kappa {row['cohen_kappa']:.3f}")  # fmt: skip
        report += [f"## {participant}", "", f"![confusion]({path.name})", "",
                   *_table(table.reset_index().rename(columns={"true_category": "true \\ chosen"}),
                           ["true \\ chosen", *CATEGORIES]), ""]  # fmt: skip
    summary = pd.DataFrame(rows)
    summary.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    pd.DataFrame(long).to_csv(out / "confusion.csv", index=False)
    files += [out / "summary.csv", out / "confusion.csv"]
    report[2:2] = ["Main trials only. Rows: the engine's category of the true shape index at the "
                   "probe; columns: the observer's choice.", "",
                   *_table(summary, list(summary.columns)), ""]  # fmt: skip
    report += [f"- note: {n}" for n in notes]
    (out / "report.md").write_text("\n".join(report) + "\n", encoding="utf-8")
    files.append(out / "report.md")
    return files, lines


# -- depth pairs ------------------------------------------------------------------------------


def circular_triads(wins: FloatArray) -> int:
    """Return the number of circular triads (i > j > k > i) of the strict majorities in a
    matrix of win counts (wins[i, j]: times i beat j)."""
    w = (wins > wins.T).astype(np.int64)
    return int(np.trace(w @ w @ w)) // 3  # each triad is counted once from each corner


def thurstone_scale(wins: FloatArray) -> FloatArray:
    """Return Thurstone's case V scale (mean 0) by least squares on the compared pairs."""
    from scipy.stats import norm

    n = wins.shape[0]
    rows, rhs = [], []
    for i in range(n):
        for j in range(i + 1, n):
            total = wins[i, j] + wins[j, i]
            if total == 0:
                continue
            p = min(max(wins[i, j] / total, 1.0 / (2 * total)), 1.0 - 1.0 / (2 * total))
            r = np.zeros(n)
            r[i], r[j] = 1.0, -1.0
            rows.append(r)
            rhs.append(float(norm.ppf(p)))
    rows.append(np.ones(n))  # mean 0
    rhs.append(0.0)
    s, *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    out: FloatArray = s
    return out


def bradley_terry(wins: FloatArray) -> FloatArray:
    """Return the Bradley-Terry log-strengths (mean 0) of a win matrix (`choix`)."""
    import choix

    data = [(i, j) for i in range(wins.shape[0]) for j in range(wins.shape[0])
            for _ in range(int(wins[i, j]))]  # fmt: skip
    s = np.asarray(choix.ilsr_pairwise(wins.shape[0], data, alpha=BT_ALPHA), dtype=np.float64)
    out: FloatArray = s - s.mean()
    return out


def _kendall(a: FloatArray, b: FloatArray) -> float:
    from scipy.stats import kendalltau

    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3:
        return math.nan
    return float(kendalltau(a[ok], b[ok]).statistic)


def pair_scales(g: pd.DataFrame) -> tuple[pd.DataFrame, FloatArray]:
    """Return each point of one participant's scene (id, image xy, true depth, wins, scales),
    and the win matrix, from its main trials."""
    a = g[["probe_a_id", "a_x_px", "a_y_px", "a_point_z_px"]].set_axis(
        ["id", "x", "y", "z"], axis=1
    )
    b = g[["probe_b_id", "b_x_px", "b_y_px", "b_point_z_px"]].set_axis(
        ["id", "x", "y", "z"], axis=1
    )
    points = pd.concat([a, b]).drop_duplicates("id").sort_values("id").reset_index(drop=True)
    index = {pid: k for k, pid in enumerate(points["id"])}
    wins = np.zeros((len(points), len(points)))
    for ra, rb, choice in zip(g["probe_a_id"], g["probe_b_id"], g["response_closer"], strict=True):
        i, j = index[ra], index[rb]
        if choice == "a":
            wins[i, j] += 1
        else:
            wins[j, i] += 1
    points["wins"] = wins.sum(axis=1)
    points["bt_scale"] = bradley_terry(wins)
    points["thurstone_scale"] = thurstone_scale(wins)
    return points, wins


def plot_depth(points: pd.DataFrame, title: str, path: Path) -> None:
    """The choices' scales against true depth, and the gauge depth where there is one."""
    plt = pyplot()
    gauge = "gauge_depth_px" in points and points["gauge_depth_px"].notna().any()
    fig, axes = plt.subplots(1, 2 if gauge else 1, figsize=(10 if gauge else 5.2, 4.4),
                             squeeze=False)  # fmt: skip
    ax = axes[0, 0]
    ax.scatter(points["z"], points["bt_scale"], s=22, label="Bradley-Terry")
    ax.scatter(points["z"], points["thurstone_scale"], s=16, marker="x", label="Thurstone V")
    ax.set_xlabel("true depth z (px)")
    ax.set_ylabel("closeness scale from the choices")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    if gauge:
        ax = axes[0, 1]
        ax.scatter(points["z"], points["gauge_depth_px"], s=22, color="tab:green")
        ax.set_xlabel("true depth z (px)")
        ax.set_ylabel("gauge reconstruction, affine-corrected (px)")
        ax.set_title("the same points from the gauge settings", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _gauge_depths(
    gauge_paths: Sequence[Path], notes: list[str]
) -> dict[tuple[str, str], tuple[Any, dict[str, Any]]]:
    """Return gauge reconstructions by (participant, scene id), with the scene's trial
    inputs (what the scene is) from their experiment."""
    from quadprobe.analysis.reconstruction import reconstruct
    from quadprobe.analysis.sources import experiment_of, surface_mask_test
    from quadprobe.analysis.summaries import trial_errors
    from quadprobe.analysis.trials import load_trials
    from quadprobe.stimuli.cache import RENDERS

    if not gauge_paths:
        return {}
    trials = trial_errors(load_trials(gauge_paths, notes))
    out: dict[tuple[str, str], tuple[Any, dict[str, Any]]] = {}
    for (source, sha, scene_id), g in trials.groupby(["source", "config_sha256", "scene_id"]):
        exp, why = experiment_of(Path(str(source)), str(sha))  # the gauge session's own
        if exp is None:
            notes.append(f"no experiment for {source} ({why}): its gauge settings are not "
                         "compared")  # fmt: skip
            continue
        scene = exp.scenes[str(scene_id)]
        keep = surface_mask_test(RENDERS.reference(scene, exp.view_camera))
        for participant, gp in g.groupby("participant"):
            rec = reconstruct(gp, scene.camera_of(exp.view_camera), keep)
            if rec is not None:
                out[(str(participant), str(scene_id))] = (rec, _scene_inputs(exp, str(scene_id)))
    return out


def _scene_inputs(exp: Any, scene_id: str) -> dict[str, Any]:
    """Return what a scene is, for comparing two experiments' scenes: its trial inputs and
    the display's geometry."""
    keep = ("display.resolution_px", "display.size_cm", "display.viewing_distance_cm",
            "display.eye_offset_px")  # fmt: skip
    prefix = f"scene {scene_id}: "
    inputs = {k: v for k, v in exp.fingerprint.items() if k.startswith(prefix) or k in keep}
    return {k.removeprefix(prefix): v for k, v in inputs.items()}


def analyze_depth_pairs(
    trials: pd.DataFrame, gauge_paths: Sequence[Path], out: Path, notes: list[str],
) -> tuple[list[Path], list[str]]:  # fmt: skip
    """Write the depth_pairs analysis; return the files and the console lines (a gauge
    session is compared through the experiment in its own sidecar)."""
    from scipy.interpolate import LinearNDInterpolator

    from quadprobe.analysis.sources import experiment_of

    files: list[Path] = []
    lines: list[str] = []
    gauges = _gauge_depths(gauge_paths, notes)
    trials.drop(columns=["source"]).to_csv(out / "trials.csv", index=False)
    files.append(out / "trials.csv")
    main = trials[~trials["practice"]]
    rows, scales = [], []
    report = ["# quadprobe analysis: depth pairs", ""]
    inputs_of: dict[str, dict[str, Any]] = {}
    for (participant, scene_id), g in main.groupby(["participant", "scene_id"], sort=True):
        points, wins = pair_scales(g)
        closeness = -points["z"].to_numpy(np.float64)
        bt = points["bt_scale"].to_numpy(np.float64)
        th = points["thurstone_scale"].to_numpy(np.float64)
        true_order = list(points["id"].iloc[np.argsort(closeness, kind="stable")])
        order = list(points["id"].iloc[np.argsort(bt, kind="stable")])
        row: dict[str, Any] = {
            "participant": participant, "scene_id": scene_id, "n_points": len(points),
            "n_trials": len(g), "proportion_correct": float(g["correct"].dropna().mean()),
            "kendall_tau_true": _kendall(bt, closeness), "order_exact": order == true_order,
            "intransitive_triads": circular_triads(wins),
            "thurstone_r_true": float(np.corrcoef(th, points["z"])[0, 1]) if len(points) > 2
            else math.nan,
            "kendall_tau_gauge": math.nan, "gauge_kendall_tau_true": math.nan,
        }  # fmt: skip
        found = gauges.get((str(participant), str(scene_id)))
        if found is not None:
            rec, gauge_inputs = found
            source = str(g["source"].iloc[0])
            sha = str(g["config_sha256"].iloc[0])
            if source not in inputs_of:
                exp, why = experiment_of(Path(source), sha)
                inputs_of[source] = {} if exp is None else _scene_inputs(exp, str(scene_id))
                if exp is None:
                    notes.append(f"no experiment for {source} ({why}): not compared with "
                                 "the gauge")  # fmt: skip
            if inputs_of[source] and inputs_of[source] == gauge_inputs:
                a, b, c, d = (float(v) for v in rec.affine)
                corrected = (rec.z_perc - b - c * rec.xy[:, 0] - d * rec.xy[:, 1]) / a
                at = LinearNDInterpolator(rec.image_xy, corrected)(points[["x", "y"]].to_numpy())
                points["gauge_depth_px"] = at
                gz = np.asarray(at, dtype=np.float64)
                row["kendall_tau_gauge"] = _kendall(bt, -gz)
                row["gauge_kendall_tau_true"] = _kendall(-gz, closeness)
                outside = int(np.isnan(gz).sum())
                if outside:
                    notes.append(
                        f"{participant}, {scene_id}: {outside} point(s) outside the gauge "
                        "probes' triangulation are left out of its comparison"
                    )
            else:
                notes.append(f"{participant}, {scene_id}: the gauge session's scene "
                             f"{scene_id!r} is not this one (surfaces, light or display "
                             "differ): not compared")  # fmt: skip
        rows.append(row)
        points.insert(0, "scene_id", scene_id)
        points.insert(0, "participant", participant)
        scales.append(points)
        path = out / f"depth_{file_safe(str(participant))}_{file_safe(str(scene_id))}.png"
        plot_depth(points, f"{participant}, {scene_id}: tau {row['kendall_tau_true']:.3f}, "
                   f"{row['intransitive_triads']} circular triads", path)  # fmt: skip
        files.append(path)
        lines.append(
            f"{participant}, {scene_id}: {len(points)} points, {len(g)} choices, "
            f"{row['proportion_correct']:.1%} correct, Kendall tau {row['kendall_tau_true']:.3f}"
            f" with the true depth (order {'exact' if row['order_exact'] else 'not exact'}), "
            f"{row['intransitive_triads']} circular triads"
            + (f"; tau with the gauge {row['kendall_tau_gauge']:.3f}"
               if not math.isnan(row["kendall_tau_gauge"]) else "")
        )  # fmt: skip
        report += [f"## {participant}, {scene_id}", "", f"![depth]({path.name})", ""]
    summary = pd.DataFrame(rows)
    summary.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    pd.concat(scales).to_csv(out / "depth_scales.csv", index=False, float_format="%.6g")
    files += [out / "summary.csv", out / "depth_scales.csv"]
    intro = (
        "Main trials only. Depth is the eye-frame z; closeness is -z. The scales are the "
        "Bradley-Terry log-strengths and Thurstone case V values of being chosen as closer."
    )
    report[2:2] = [intro, "", *_table(summary, list(summary.columns)), ""]
    report += [f"- note: {n}" for n in notes]
    (out / "report.md").write_text("\n".join(report) + "\n", encoding="utf-8")
    files.append(out / "report.md")
    return files, lines


# -- slant discrimination ---------------------------------------------------------------------


def plot_psychometric(g: pd.DataFrame, fit: Any, title: str, path: Path) -> None:
    """The proportion of comparison choices at each difference (area: trials there), the
    fitted function, the PSE and the JND."""
    from quadprobe.psychometric import probability

    plt = pyplot()
    per = g.groupby("difference_deg")["chose_comparison"].agg(["mean", "size"]).reset_index()
    fig, ax = plt.subplots(figsize=(6.0, 4.4))
    ax.scatter(per["difference_deg"], per["mean"], s=12 + 8 * per["size"], alpha=0.6,
               label="choices (area: trials)")  # fmt: skip
    x = np.linspace(float(g["difference_deg"].min()), float(g["difference_deg"].max()), 300)
    ax.plot(x, probability(x, fit.pse_deg, fit.sigma_deg, fit.lapse), color="black",
            label=f"fit: PSE {fit.pse_deg:.2f} +- {fit.pse_se_deg:.2f}, JND {fit.jnd_deg:.2f} "
            f"+- {fit.jnd_se_deg:.2f} deg, lapse {fit.lapse:.3f}")  # fmt: skip
    ax.axvline(fit.pse_deg, color="grey", lw=0.8)
    ax.axvspan(fit.pse_deg, fit.pse_deg + fit.jnd_deg, color="grey", alpha=0.15)
    ax.set_xlabel("comparison slant minus standard slant (deg)")
    ax.set_ylabel("P(comparison judged more slanted)")
    ax.set_ylim(-0.03, 1.03)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def analyze_slant(
    trials: pd.DataFrame, out: Path, notes: list[str]
) -> tuple[list[Path], list[str]]:
    """Write the slant_2afc analysis: per participant and standard, the psychometric function
    fitted by maximum likelihood to every main trial (procedures and catch trials alike)."""
    from quadprobe.psychometric import fit_psychometric

    files: list[Path] = []
    lines: list[str] = []
    trials.drop(columns=["source"]).to_csv(out / "trials.csv", index=False)
    files.append(out / "trials.csv")
    main = trials[~trials["practice"]]
    rows = []
    report = ["# quadprobe analysis: slant discrimination", ""]
    for (participant, scene_id), g in main.groupby(["participant", "scene_id"], sort=True):
        fit = fit_psychometric(g["difference_deg"].to_numpy(np.float64),
                               g["chose_comparison"].to_numpy(bool))  # fmt: skip
        catch = g[g["catch"]]
        last = g[~g["catch"]].sort_values("trial_index").groupby("procedure_id").last()
        row = {
            "participant": participant, "scene_id": scene_id,
            "standard_slant_deg": float(g["standard_slant_deg"].iloc[0]), "n_trials": len(g),
            "pse_deg": fit.pse_deg, "pse_se_deg": fit.pse_se_deg, "jnd_deg": fit.jnd_deg,
            "jnd_se_deg": fit.jnd_se_deg, "lapse": fit.lapse, "lapse_se": fit.lapse_se,
            "catch_correct": float(catch["correct"].mean()) if len(catch) else math.nan,
            "procedures_pse_deg": "; ".join(f"{v:.3g}" for v in last["posterior_pse_deg"]),
        }  # fmt: skip
        rows.append(row)
        path = out / f"psychometric_{file_safe(str(participant))}_{file_safe(str(scene_id))}.png"
        plot_psychometric(
            g,
            fit,
            f"{participant}, {scene_id} (standard "
            f"{row['standard_slant_deg']:.1f} deg): {len(g)} trials",
            path,
        )
        files.append(path)
        lines.append(f"{participant}, {scene_id}: PSE {fit.pse_deg:.2f} +- {fit.pse_se_deg:.2f} "
                     f"deg, JND {fit.jnd_deg:.2f} +- {fit.jnd_se_deg:.2f} deg, lapse "
                     f"{fit.lapse:.3f} ({len(g)} trials)")  # fmt: skip
        report += [f"## {participant}, {scene_id}", "", f"![psychometric]({path.name})", ""]
    summary = pd.DataFrame(rows)
    summary.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    files.append(out / "summary.csv")
    intro = (
        "Main trials only. P(comparison judged more slanted) = lapse/2 + (1 - lapse) "
        "Phi((d - PSE) / sigma), fitted by maximum likelihood; JND = 0.674 sigma (from 50 % "
        "to 75 %); +- one standard error from the observed Fisher information."
    )
    report[2:2] = [intro, "", *_table(summary, list(summary.columns)), ""]
    report += [f"- note: {n}" for n in notes]
    (out / "report.md").write_text("\n".join(report) + "\n", encoding="utf-8")
    files.append(out / "report.md")
    return files, lines

"""The accuracy study's tables, summary.md, and the README's generated section."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from quadprobe.benchmarks.catalogue import EDGE_PX, FAIL_NORMAL_DEG
from quadprobe.benchmarks.machine import machine_line
from quadprobe.markdown import markdown_table


def _g(x: float, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}" if abs(x) < 1e-3 or abs(x) >= 1e4 else f"{x:.{digits + 1}g}"


def _count(n: int) -> str:
    """A count, or "-" where the method has none (-1: the floor draws nothing to compare)."""
    return "-" if n < 0 else str(n)


def scene_table(rows: list[dict[str, Any]], scene: str) -> list[str]:
    body = []
    for r in rows:
        if r["scene"] != scene:
            continue
        tri = f" ({r['triangles']} tri)" if r["triangles"] else ""
        body.append([
            f"{r['method']}{tri}", _g(r["ms_median"]), _g(r.get("x_floor", math.nan)),
            _g(r["normal_err_max_deg"]),
            _g(r["normal_err_p99_deg"]), _g(r["t_rel_err_max"]), _count(r["hit_mismatch"]),
            _g(r["mpmath_normal_err_max_deg"]), _count(r["mpmath_wrong"]), _g(r["lum_err_mean"]),
        ])  # fmt: skip
    head = [
        "method",
        "ms",
        "x floor",
        "normal max deg",
        "normal p99 deg",
        "t rel max",
        "hit/miss diff",
        "mpmath normal max deg",
        "mpmath wrong",
        "lum err mean",
    ]
    return markdown_table(head, body)


def stiff_matrix(rows: list[dict[str, Any]]) -> list[str]:
    methods = list(dict.fromkeys(r["method"] for r in rows))
    body = []
    for case in dict.fromkeys(r["case"] for r in rows):
        cells = [case]
        for m in methods:
            r = next(x for x in rows if x["case"] == case and x["method"] == m)
            if r["status"].startswith("not applicable"):
                cells.append("n/a")
            elif r["status"] == "ok":
                cells.append(f"{_g(r['normal_err_max_deg'])} ok")
            else:
                cells.append(f"**FAIL** {_g(r['normal_err_max_deg'])}, {r['wrong_hit_miss']} wrong")
        body.append(cells)
    return markdown_table(["case", *methods], body, left_columns=1 + len(methods))


def scaling_table(scale: list[dict[str, Any]], exps: dict[str, float]) -> list[str]:
    body = []
    for w, h in dict.fromkeys((r["width"], r["height"]) for r in scale):
        cells = [f"{w}x{h}"]
        for m in exps:
            r = next((x for x in scale if x["method"] == m and x["width"] == w), None)
            cells.append(_g(r["ms_median"]) if r else "-")
        body.append(cells)
    exps_row = ["fitted exponent", *(f"{v:.2f}" for v in exps.values())]
    return markdown_table(["resolution (ms)", *exps], [*body, exps_row])


def leave_out_table(leave: list[dict[str, Any]]) -> list[str]:
    body = [
        [r["scene"], _g(r["specialised_ms"]), _g(r["all_features_ms"]),
         f"{r['all_features_ratio']:.2f}", _g(r["unculled_ms"]), f"{r['unculled_ratio']:.2f}",
         "yes" if r["same_image_all_features"] and r["same_image_unculled"] else "NO"]
        for r in leave
    ]  # fmt: skip
    head = ["scene", "specialised ms", "all-features ms", "all / specialised", "unculled ms",
            "unculled / culled", "same image"]  # fmt: skip
    return markdown_table(head, body)


def write_report(
    out: Path,
    facts: dict[str, Any],
    rows: list[dict[str, Any]],
    stiff: list[dict[str, Any]],
    types: list[dict[str, Any]],
    scale: list[dict[str, Any]],
    exps: dict[str, float],
    leave: list[dict[str, Any]],
    options: str,
    image_prefix: str = "",
) -> tuple[str, str]:
    """Write summary.md (everything) and readme.md (the README's section); return both.

    `image_prefix` is the path from the README to `out`, for the README's image links.
    """
    machine = machine_line(facts)
    scenes = list(dict.fromkeys(r["scene"] for r in rows if r["scene"] != "scaling egg"))
    n_px = rows[0]["mpmath_pixels"] if rows else 0
    legend = [
        "Columns: median render ms; x floor = a GLSL method's time over the floor's "
        "(glsl-floor: a constant colour over the same rectangle); "
        "normal max/p99 and t against the float64 NumPy reference over "
        "every pixel where both hit (for the reference itself: against mpmath at the sampled "
        "pixels); hit/miss diff = pixels where the method and the reference disagree; mpmath "
        f"columns at {n_px} sampled pixels (wrong = disagreements farther than {EDGE_PX:g} px "
        "from an edge); lum err = mean absolute relative-luminance error over the traced window "
        "against a supersampled float64 image.", "",
    ]  # fmt: skip
    case_legend = [
        f"Cell: worst normal error in degrees against mpmath at {n_px} sampled pixels; **FAIL** = "
        f"any wrong hit/miss or a normal error above {FAIL_NORMAL_DEG} deg; n/a = no such "
        "tessellation.", "",
    ]  # fmt: skip

    def heading(scene: str) -> str:
        first = next(r for r in rows if r["scene"] == scene)
        return f"{scene} ({first['scene_kind']}, {first['width']}x{first['height']})"

    lines = ["# quadprobe bench", "", f"Machine: {machine}.", "", f"Options: {options}.", ""]
    lines += ["![error against time](error_vs_time.png)", "",
              "![luminance error against time](luminance_vs_time.png)", "", *legend]  # fmt: skip
    for scene in scenes:
        lines += [f"## {heading(scene)}", "", *scene_table(rows, scene)]
    lines += ["## Stiff cases (docs/design.md section 4)", "", *case_legend, *stiff_matrix(stiff)]
    lines += ["## One case per surface type", "", *case_legend, *stiff_matrix(types)]
    lines += ["## Scaling", "", "![scaling](scaling.png)", "", *scaling_table(scale, exps)]
    lines += ["## Leave-out (GLSL float32, display image)", "", *leave_out_table(leave)]
    summary = "\n".join(lines)
    (out / "summary.md").write_text(summary + "\n")

    headline = [s for s in scenes if s.startswith("egg")][:1] or scenes[:1]
    headline += [s for s in scenes if "pancake" in s or "checker" in s]
    readme = [f"Measured by `quadprobe bench` ({options}) on {machine}.", "",
              f"![error against time]({image_prefix}error_vs_time.png)", "", *legend]  # fmt: skip
    for scene in headline:
        readme += [f"**{heading(scene)}**", "", *scene_table(rows, scene)]
    readme += [
        "**Stiff cases** (docs/design.md section 4):",
        "",
        *case_legend,
        *stiff_matrix(stiff),
    ]
    readme += ["**One case per surface type:**", "", *stiff_matrix(types)]
    readme += [f"**Scaling** ([plot]({image_prefix}scaling.png)): the egg at the same angular "
               "size on each screen.", "", *scaling_table(scale, exps)]  # fmt: skip
    readme += ["**Leave-out**: the specialised program against one with every optional feature "
               "compiled in, and bounds culling against drawing the whole screen (GLSL float32).",
               "", *leave_out_table(leave)]  # fmt: skip
    readme_text = "\n".join(readme).rstrip()
    (out / "readme.md").write_text(readme_text + "\n")
    return summary, readme_text


README_BEGIN = "<!-- bench:begin (generated by quadprobe bench --update-readme) -->"
README_END = "<!-- bench:end -->"


def update_readme(readme: Path, section: str) -> None:
    """Replace the README's text between the bench markers with a new section."""
    text = readme.read_text(encoding="utf-8")
    if README_BEGIN not in text or README_END not in text:
        raise ValueError(f"{readme}: no '{README_BEGIN}' ... '{README_END}' markers to replace")
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    readme.write_text(f"{head}{README_BEGIN}\n{section}\n{README_END}{tail}", encoding="utf-8")


def write_csv(path: Path, rows: list[dict[str, Any]], columns: list[str] | None = None) -> None:
    import pandas as pd

    frame = pd.DataFrame(rows, columns=columns)
    frame.to_csv(path, index=False, float_format="%.6g")

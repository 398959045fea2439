"""How precisely slant_2afc's procedures measure a JND: simulated runs, fitted, counted.

For observers with JNDs of 1.5, 2.5 and 4 degrees (no lapse), runs of 150 trials of one QUEST+
procedure over experiments/slant.yaml's domain (-12 to 12 degrees by 1.5), each run's choices
fitted by maximum likelihood (`quadprobe.psychometric`): the distribution of fitted over
true JND, the share of runs within 25 %, and the trials that the expected Fisher information of
the differences the procedures placed says a JND within 25 % in 80 % of runs needs (lapse
known). Writes slant.md and slant_jnd.png (the distributions).

    quadprobe bench --study slant [--quick] [--out DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from quadprobe.config import build_experiment
from quadprobe.examples import example_path
from quadprobe.markdown import markdown_table
from quadprobe.progress import Progress
from quadprobe.psychometric import simulate_runs
from quadprobe.tasks.slant_2afc import spec_of

#: (observer JND in degrees, runs at full size)
OBSERVERS = ((1.5, 100), (2.5, 200), (4.0, 100))
TRIALS = 150


def run(out: Path, *, quick: bool = False) -> str:
    """Run the study; write out/slant.md and out/slant_jnd.png and return the Markdown."""
    exp, _ = build_experiment(example_path("slant.yaml"), resolve=False)
    spec = spec_of(exp)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for k, (jnd, runs) in enumerate(OBSERVERS):
        n = 6 if quick else runs
        progress = Progress(n, sys.stderr, label=f"slant study, JND {jnd:g} deg")

        def step(i: int, total: int, progress: Progress = progress) -> None:
            progress.step(f"run {i}")

        results.append(simulate_runs(runs=n, trials=TRIALS, jnd_deg=jnd, spec=spec,
                                     seed=7000 + k, progress=step))  # fmt: skip
    rows = []
    for r in results:
        p = r.percentiles()
        rows.append([f"{r.true_jnd_deg:g}", str(len(r.fitted_jnd_deg)), str(r.trials),
                     f"{r.within:.1%}", *(f"{p[q]:.3f}" for q in ("p5", "p25", "median", "p75",
                                                                  "p95")),
                     str(r.trials_needed)])  # fmt: skip
    text = "\n".join([
        "# slant_2afc: the fitted JND of simulated runs", "",
        f"One QUEST+ procedure of {TRIALS} trials a run over the domain "
        f"{spec.min_deg:g} to {spec.max_deg:g} deg by {spec.step_deg:g}, an observer without "
        "lapses; each run fitted by maximum likelihood (PSE, sigma and lapse). Fitted over true "
        "JND:", "",
        *markdown_table(["true JND deg", "runs", "trials", "within 25 %", "p5", "p25",
                         "median", "p75", "p95", "trials needed (Fisher)"], rows),
        "", "![the distributions](slant_jnd.png)", "",
    ])  # fmt: skip
    (out / "slant.md").write_text(text, encoding="utf-8")
    _plot(results, out / "slant_jnd.png")
    return text


def _plot(results: list[Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    bins = [float(v) for v in np.linspace(0.4, 1.6, 49)]
    for r in results:
        ax.hist(r.fitted_jnd_deg / r.true_jnd_deg, bins=bins, histtype="step", linewidth=1.5,
                label=f"JND {r.true_jnd_deg:g} deg: {r.within:.0%} within 25 %")  # fmt: skip
    ax.axvspan(0.75, 1.25, color="grey", alpha=0.12)
    ax.set_xlabel("fitted JND / true JND")
    ax.set_ylabel("runs")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

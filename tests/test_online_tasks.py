"""The keyed tasks in the participant's browser, reached through the task registry: depth pairs
through `quadprobe serve`, shape categories through JATOS (the stand-in); the page answers with
real key presses, and each server's CSV equals `simulate` of the same participant and seed
(a noiseless observer: the same answers) in every column but the times."""

from __future__ import annotations

import json

from quadprobe.benchmarks.web import DRILL_EXPERIMENT
from quadprobe.online.bundle import export_bundle, web_tasks
from quadprobe.online.drive import answer_keyed, open_participant, step_is
from quadprobe.online.jatos import export_jatos, import_results
from quadprobe.tasks import TASKS
from tests.test_jatos import Jatos
from tests.test_online import DEMO, csv_rows, matches_simulate, serve_study


def test_the_registry_says_which_tasks_a_browser_runs() -> None:
    assert web_tasks() == ["gauge", "depth_pairs", "shape_index"]
    for name, task in TASKS.items():
        if name not in web_tasks():
            assert task.web_refusal != "its trials are not run in a browser", name  # its own


def test_depth_pairs_in_the_browser_records_what_simulate_records(tmp_path) -> None:
    """Each trial's two labelled dots blink in turn, then the question; the participant presses
    1 when A is the closer point and B otherwise (the page's keys: 1, A, 2, B)."""
    from quadprobe.config import build_experiment
    from quadprobe.web.browser import chromium

    exp_path = tmp_path / "pairs.yaml"
    exp_path.write_text(DRILL_EXPERIMENT.replace("design: {repetitions: 3,", "design: "
                        "{task: depth_pairs, repetitions: 1,").replace("name: drill",
                        "name: pairs"))  # fmt: skip
    export_bundle(exp_path, tmp_path / "bundle")
    study = json.loads((tmp_path / "bundle" / "study.json").read_text())
    assert study["runner"] == "keyed" and study["task"]["keys"] == ["1", "a", "2", "b"]
    _, probes = build_experiment(exp_path)
    depth = {p.spec.id: float(p.point.point[2]) for p in probes}
    server = serve_study(tmp_path / "bundle", tmp_path / "web", ["P05"], experiment=exp_path)
    try:
        with chromium() as browser:
            page = open_participant(browser, server.url("P05"))
            trials = []

            def choose(t: dict) -> str:
                trials.append(t)
                assert set(t) >= {"marks", "labels", "blink"} and "a_point_z_px" not in t
                near_a = depth[t["probe_id"]] < depth[t["second_probe_id"]]
                return "1" if near_a else ("b" if len(trials) % 2 else "2")

            answer_keyed(page, choose)
    finally:
        server.stop()
    assert len(trials) == 14 and all(t["labels"] == ["A", "B"] for t in trials)
    assert matches_simulate(exp_path, "P05", tmp_path / "web", tmp_path / "sim",
                            "--depth-noise-px", "0") == 14  # fmt: skip
    web = csv_rows(tmp_path / "web")
    assert all(r["correct"] == "true" for r in web)


def test_shape_categories_in_the_browser_through_jatos(tmp_path) -> None:
    """The demo as a shape_index study in JATOS: the participant names each dot's true shape
    with its key; after `import-jatos` the CSV is `simulate`'s."""
    from quadprobe.config import build_experiment
    from quadprobe.tasks.shape_index import KEYS, shape_truth
    from quadprobe.web.browser import chromium

    exp_path = tmp_path / "shapes.yaml"
    exp_path.write_text(DEMO.read_text().replace("design: {repetitions: 2,", "design: "
                        "{task: shape_index, repetitions: 1,"))  # fmt: skip
    exp, probes = build_experiment(exp_path)
    key_of = {c: k for k, c in KEYS.items()}
    truth = {p.spec.id: key_of[shape_truth(exp, p)["true_category"]] for p in probes}
    jatos = Jatos(export_jatos(exp_path, tmp_path, ["P06"], 1), tmp_path / "results")
    try:
        with chromium() as browser:
            page = open_participant(browser, jatos.link("P06"))
            page.wait_for_function(step_is("instructions"), timeout=180_000)
            assert "Escape" not in page.inner_text("#page")  # the page has no pause key
            answer_keyed(page, lambda t: truth[t["probe_id"]])
    finally:
        jatos.stop()
    s = import_results(tmp_path / "results", exp_path, tmp_path / "data")
    assert s.refused == s.conflicts == [] and s.sessions["P06/1"]["recorded"] == 8
    assert matches_simulate(exp_path, "P06", tmp_path / "data", tmp_path / "sim",
                            "--shape-noise", "0") == 8  # fmt: skip
    web = csv_rows(tmp_path / "data")
    assert all(r["correct"] == "true" for r in web)
    assert len({r["response_category"] for r in web}) >= 2  # more than one key pressed

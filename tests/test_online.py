"""Online sessions end to end: `export-web`'s bundle served by `quadprobe serve`'s application
(Starlette on uvicorn, on the loopback address), the page in headless Chromium driven by real
key and mouse events (Playwright), and the server's CSV against `simulate` of the same
participant and seed."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from quadprobe.benchmarks.web import DRILL_EXPERIMENT
from quadprobe.online.bundle import export_bundle
from quadprobe.online.drive import answer_trials, drill, open_participant, step_is, stored_once
from quadprobe.online.server import Study, ThreadServer, make_app, read_links
from quadprobe.session.observer import SimulatedObserver
from tests.cli_run import run
from tests.test_web_kernel import TEN_BIT_HIGHP

ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "experiments" / "demo.yaml"
#: Columns that hold times (the browser's clock, not the simulation's) and may differ.
TIMES = {"rt_s", "stimulus_onset_s", "response_s", "frames_dropped", "timestamp_utc"}


def csv_rows(folder: Path) -> list[dict[str, str]]:
    """The rows of the one session CSV in a folder."""
    with open(next(folder.glob("*.csv"))) as f:
        return list(csv.DictReader(f))


def same_but_times(online: Path, simulated: Path) -> int:
    """Assert that the session CSVs of two folders agree in every column but the times; return
    how many rows they hold."""
    web, sim = csv_rows(online), csv_rows(simulated)
    assert len(web) == len(sim) > 0
    for a, b in zip(web, sim, strict=True):
        assert {k: v for k, v in a.items() if k not in TIMES} == {
            k: v for k, v in b.items() if k not in TIMES
        }
    return len(web)


def matches_simulate(experiment: Path, participant: str, online: Path, sim: Path,
                     *options: str) -> int:  # fmt: skip
    """Run `simulate` of the participant's session 1 (with `options`, the observer's) into
    `sim`; assert the online session's CSV in `online` equals it in every column but the times;
    return how many rows they hold."""
    code, _, err = run("simulate", str(experiment), "--participant", participant, "--out-dir",
                       str(sim), "--no-draw", *options)  # fmt: skip
    assert code == 0, err
    return same_but_times(online, sim)


def serve_study(
    bundle: Path, out_dir: Path, participants: list[str], experiment: Path = DEMO
) -> ThreadServer:
    """`quadprobe serve`'s application on uvicorn in a thread of the test."""
    return ThreadServer(Study(bundle, experiment, out_dir, read_links(out_dir, participants, 1)))


def test_a_participant_in_the_browser_records_what_simulate_records(tmp_path) -> None:
    """The page's session through real events; the server's CSV equals `simulate` of the same
    participant and seed, whose observer's mouse moves in whole pixels of the same screen
    (`--pointer-scale`), in every column but the times; the sidecar holds the page's checks
    and its measured geometry."""
    from quadprobe.config import build_experiment
    from quadprobe.web.browser import chromium

    export_bundle(DEMO, tmp_path / "bundle")
    server = serve_study(tmp_path / "bundle", tmp_path / "web", ["P01"])
    _, probes = build_experiment(DEMO)
    try:
        with chromium() as browser:
            page = open_participant(browser, server.url("P01"))
            scale = answer_trials(page, probes, SimulatedObserver(noise_deg=5.0, seed=7))
    finally:
        server.stop()
    assert matches_simulate(DEMO, "P01", tmp_path / "web", tmp_path / "sim", "--noise-deg", "5",
                            "--seed", "7", "--pointer-scale", repr(scale)) == 14  # fmt: skip
    sidecar = json.loads(next((tmp_path / "web").glob("sub-*.json")).read_text())
    reports = {r["kind"]: r for r in sidecar["starts"][-1]["browser_reports"]}
    assert all(r["pass"] for r in reports["checks"]["scenes"].values())
    g = reports["geometry"]
    # the card: 100 CSS px over 85.60 mm; the blind spot pressed once the dot is 112 CSS px off,
    # reaching the page within half a second of its sweep (60 px a second: 30 px) on a busy
    # machine: the distance is the offset over tan(13.5 deg)
    assert math.isclose(g["device_px_per_mm"], 100 / 85.6) and g["blind_spot_readings"] == 5
    lo, hi = (o / (100 / 85.6) / math.tan(math.radians(13.5)) for o in (112.0, 142.0))
    assert lo <= g["viewing_distance_mm"] <= hi
    assert g["scale"] == scale and sidecar["trials_on_disk"] == 14


# -- the server's rules, through its application (Starlette's test client) -------------------


def _client(tmp_path):
    from starlette.testclient import TestClient

    export_bundle(DEMO, tmp_path / "bundle")
    links = read_links(tmp_path / "web", ["P01", "P02"], 1)
    study = Study(tmp_path / "bundle", DEMO, tmp_path / "web", links)
    token = next(t for t, v in links.items() if v["participant"] == "P01")
    return TestClient(make_app(study)), token


def _report(trial: dict, **change) -> dict:
    body = {"trial_index": trial["index"], "probe_id": trial["probe_id"],
            "stimulus_onset_s": 1.0, "response_shown_s": 1.6, "response_s": 2.5,
            "frames_dropped": 0,
            "events": [["drag", 12.5, -3.0], ["key", "left", True], ["key", "space", False]]}  # fmt: skip
    body.update(change)
    return body


def test_each_trial_is_stored_once_and_out_of_schedule_reports_are_refused(tmp_path) -> None:
    client, token = _client(tmp_path / "b")
    with client:
        info = client.get(f"/api/{token}/session").json()
        assert info["participant"] == "P01" and info["next"] == 0 and len(info["trials"]) == 14
        assert "true_slant_deg" not in json.dumps(info)  # no truth goes to the page
        first, second = info["trials"][0], info["trials"][1]
        r = client.post(f"/api/{token}/trial", json=_report(first))
        assert r.status_code == 200 and r.json() == {"status": "recorded", "next": 1, "done": False}
        r = client.post(f"/api/{token}/trial", json=_report(first))  # a send retried
        assert r.status_code == 200 and r.json()["status"] == "duplicate"
        refused = {
            "ahead": _report(info["trials"][3]),
            "beyond": _report(first, trial_index=99),
            "probe": _report(second, probe_id="elsewhere"),
            "time": _report(second, response_s=float("nan")),
            "event": _report(second, events=[["jump", 1, 2]]),
            "unended": _report(second, events=[["drag", 1.0, 2.0]]),
            "after the answer": _report(second, events=[["key", "enter", False], ["drag", 1, 2]]),
            "escape": _report(second, events=[["key", "escape", False]]),
            "index": _report(second, trial_index="1"),
        }
        for why, body in refused.items():
            r = client.post(f"/api/{token}/trial", content=json.dumps(body).encode())
            assert r.status_code == 409 and r.json()["next"] == 1, why
        assert "comes first" in client.post(f"/api/{token}/trial",
                                             json=refused["ahead"]).json()["error"]  # fmt: skip
        assert client.post(f"/api/{token}/trial", content=b"{not json").status_code == 400
        assert client.get("/api/unknown/session").status_code == 404
        assert client.get(f"/p/{token}/").headers["content-type"].startswith("text/html")
        assert client.get(f"/p/{token}/links.json").status_code == 404  # only the bundle
        assert client.get(f"/p/{token}/../web/links.json").status_code == 404
    rows = next((tmp_path / "b" / "web").glob("*.csv")).read_text().splitlines()
    assert len(rows) == 2  # the header and trial 0, once


def test_a_restarted_server_keeps_the_links_and_resumes_the_session(tmp_path) -> None:
    client, token = _client(tmp_path)
    with client:
        info = client.get(f"/api/{token}/session").json()
        client.post(f"/api/{token}/trial", json=_report(info["trials"][0]))
    again, token2 = _client(tmp_path)  # the same folder: links.json read back
    assert token2 == token
    with again:
        info = again.get(f"/api/{token}/session").json()
        assert info["next"] == 1
        r = again.post(f"/api/{token}/trial", json=_report(info["trials"][1]))
        assert r.json()["status"] == "recorded"
    sidecar = json.loads(next((tmp_path / "web").glob("sub-P01*.json")).read_text())
    assert [s["kind"] for s in sidecar["starts"]] == ["start", "resume"]
    assert sidecar["trials_on_disk"] == 2


def test_export_refuses_what_a_browser_cannot_run(tmp_path) -> None:
    for name, why in (("stiff.yaml", "float32 would draw it"), ("stereo.yaml", "display.stereo"),
                      ("slant.yaml", "design.task slant_2afc: its QUEST+ procedures"),
                      ("shape_setting.yaml", "does not draw its scale"),
                      ("motion.yaml", "moving scenes")):  # fmt: skip
        code, _, err = run("export-web", str(ROOT / "experiments" / name), "--out",
                           str(tmp_path / name))  # fmt: skip
        assert code == 2 and why in err, (name, err)
    (tmp_path / "file").write_text("x")
    code, _, err = run("export-web", str(DEMO), "--out", str(tmp_path / "file"))
    assert code == 2 and "is a file" in err
    code, out, _ = run("export-web", str(DEMO), "--out", str(tmp_path / "ok"))
    assert code == 0 and "study.json" in out
    study = json.loads((tmp_path / "ok" / "study.json").read_text())
    assert set(study["scenes"]) == {"egg", "saddle"} and study["task"] == {"name": "gauge"}
    assert study["runner"] == "gauge" and "Escape" not in study["instructions"]
    assert len(study["scenes"]["egg"]["samples"]) == 600
    code, _, err = run("serve", str(DEMO), "--bundle", str(tmp_path), "--participants", "P1",
                       "--out-dir", str(tmp_path / "d"))  # fmt: skip
    assert code == 2 and "not an exported study" in err
    code, _, err = run("serve", str(DEMO), "--bundle", str(tmp_path / "ok"), "--participants",
                       "P-1", "--out-dir", str(tmp_path / "d"))  # fmt: skip
    assert code == 2 and "letters and digits" in err


def test_two_hundred_participants_at_once_store_every_trial_once(tmp_path) -> None:
    """`quadprobe serve` (its own process, loopback) under 200 simulated participants released
    together, every fifth trial sent twice: all 2,800 trials stored once, none lost, every
    repeat acknowledged as a duplicate; the acknowledgement times are measured (figures in
    `bench --study web`, not asserted: the machine is shared)."""
    from quadprobe.online.load import load_test

    export_bundle(DEMO, tmp_path / "bundle")
    r = load_test(DEMO, tmp_path / "bundle", tmp_path / "data", 200)
    assert r.errors == []
    assert r.scheduled == r.trials_sent == r.stored == 200 * 14
    assert r.lost == 0 and r.duplicated == 0
    assert r.repeats_sent == r.repeats_acknowledged == 200 * 2
    assert len(r.ack_ms) == 2800 and r.p99_ms >= r.median_ms > 0


def test_sends_dropped_and_a_tab_closed_mid_session_lose_and_repeat_nothing(tmp_path) -> None:
    """Quick variant of the drill (`bench --study web` runs 20 sessions): 3 sessions whose trial
    reports are dropped 10 % of the time (half before the server, half with the answer lost
    after it stored the trial) and whose tab is closed at a random trial's gauge and reopened:
    every trial stored once; the reopened page keeps the measured geometry and resumes."""
    from quadprobe.config import build_experiment
    from quadprobe.web.browser import chromium

    exp_path = tmp_path / "egg_online.yaml"
    exp_path.write_text(DRILL_EXPERIMENT)
    export_bundle(exp_path, tmp_path / "bundle")
    ids = ["D1", "D2", "D3"]
    server = serve_study(tmp_path / "bundle", tmp_path / "web", ids, experiment=exp_path)
    _, probes = build_experiment(exp_path)
    try:
        with chromium() as browser:
            report = drill(browser, server.url, ids, probes, drop_rate=0.1, seed=3)
    finally:
        server.stop()
    count = stored_once(tmp_path / "web", 14)
    assert count == {"sessions": 3, "lost": 0, "duplicated": 0}, report
    assert sum(report["dropped"].values()) > 0
    sidecars = [json.loads(p.read_text()) for p in (tmp_path / "web").glob("sub-*.json")]
    for sc in sidecars:
        kinds = [r["kind"] for r in sc["starts"][-1]["browser_reports"]]
        assert kinds.count("checks") == 2 and "geometry kept" in kinds


def test_the_page_refuses_a_browser_whose_highp_has_10_bits(tmp_path) -> None:
    """The served page in a browser told (before any script runs) that highp has 10 mantissa
    bits: it shows no stimulus, tells the participant why, and the server's sidecar records the
    refusal; no trial is run."""
    from quadprobe.web.browser import chromium

    export_bundle(DEMO, tmp_path / "bundle")
    server = serve_study(tmp_path / "bundle", tmp_path / "web", ["P09"])
    try:
        with chromium() as browser:
            page = browser.new_page()
            page.add_init_script(TEN_BIT_HIGHP)
            page.goto(server.url("P09"))
            page.wait_for_function(step_is("refused"), timeout=60_000)
            text = page.inner_text("#page")
    finally:
        server.stop()
    assert "cannot show the study exactly" in text and "10 mantissa bits" in text
    sidecar = json.loads(next((tmp_path / "web").glob("sub-P09*.json")).read_text())
    reports = sidecar["starts"][-1]["browser_reports"]
    assert reports[0]["kind"] == "refused" and "10 mantissa bits" in reports[0]["problems"][0]
    assert sidecar["trials_on_disk"] == 0

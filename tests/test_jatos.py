"""The JATOS path: `export-web --jatos`'s study archive, the page through the JATOS stand-in
(the publix routes jatos.js calls, `quadprobe.online.standin`) in headless Chromium, and
`import-jatos` turning the result data into the lab's session files."""

from __future__ import annotations

import json
import time
import zipfile
from pathlib import Path

import pytest

from quadprobe.benchmarks.web import DRILL_EXPERIMENT
from quadprobe.online.drive import (
    JATOS_SENDS,
    answer_trials,
    drill,
    open_participant,
    stored_once,
    take_geometry,
)
from quadprobe.online.jatos import LINE_FORMAT, export_jatos, import_results
from quadprobe.online.server import ThreadServer
from quadprobe.online.session import page_schedule
from quadprobe.online.standin import (
    STUDY_CODE,
    ArchiveError,
    JatosStandIn,
    make_standin_app,
    read_archive,
    study_link,
)
from quadprobe.session.observer import SimulatedObserver
from quadprobe.session.runner import plan_session
from tests.cli_run import run
from tests.test_online import matches_simulate

ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "experiments" / "demo.yaml"

#: The fields JATOS's importer binds from a .jas of serial version 3 (the JsonForIO views of
#: models/common/Study.java, Component.java and Batch.java in JATOS 3.10).
STUDY_FIELDS = {"uuid", "title", "description", "groupStudy", "linearStudy", "allowPreview",
                "dirName", "comments", "studyInput", "endRedirectUrl", "studyEntryMsg",
                "componentList", "batchList"}  # fmt: skip
COMPONENT_FIELDS = {"uuid", "title", "htmlFilePath", "reloadable", "active", "comments",
                    "componentInput"}  # fmt: skip
BATCH_FIELDS = {"uuid", "title", "active", "maxActiveMembers", "maxTotalMembers",
                "maxTotalWorkers", "allowedWorkerTypes", "comments", "batchInput"}  # fmt: skip


class Jatos:
    """The stand-in on uvicorn in a thread; `link(p)` is a participant's study link."""

    def __init__(self, jzip: Path, results: Path) -> None:
        self.standin = JatosStandIn(jzip, results)
        self.server = ThreadServer(app=make_standin_app(self.standin))

    def link(self, participant: str | None) -> str:
        return study_link(self.server.port, participant)

    def stop(self) -> None:
        self.server.stop()


def test_the_archive_is_a_jatos_study_with_each_schedule_and_no_truth(tmp_path) -> None:
    code, out, err = run("export-web", str(DEMO), "--out", str(tmp_path / "a"), "--jatos",
                         "--participants", "P01,P02", "--session", "2")  # fmt: skip
    assert code == 0, err
    jzip = tmp_path / "a" / "demo.jzip"
    assert str(jzip) in out and "?participant=ID" in out
    with zipfile.ZipFile(jzip) as z:
        names = z.namelist()
        jas = json.loads(z.read("quadprobe_demo.jas"))
        html = z.read("quadprobe_demo/index.html").decode()
        study = json.loads(z.read("quadprobe_demo/study.json"))
    assert sorted(names) == [
        "quadprobe_demo.jas",
        "quadprobe_demo/index.html",
        "quadprobe_demo/kernel.js",
        "quadprobe_demo/runner.js",
        "quadprobe_demo/study.json",
    ]  # fmt: skip  (JATOS serves jatos.js)
    assert jas["version"] == "3" and set(jas["data"]) == STUDY_FIELDS
    data = jas["data"]
    assert data["dirName"] == "quadprobe_demo"
    (component,) = data["componentList"]
    assert set(component) == COMPONENT_FIELDS and component["reloadable"] is True
    assert component["htmlFilePath"] == "index.html"
    (batch,) = data["batchList"]
    assert set(batch) == BATCH_FIELDS and "PersonalSingle" in batch["allowedWorkerTypes"]
    assert html.index('src="jatos.js"') < html.index('src="kernel.js"') < html.index("runner.js")
    j = study["jatos"]
    assert j["session"] == 2 and j["line_format"] == LINE_FORMAT and set(j["schedules"]) == {
        "P01", "P02"}  # fmt: skip
    for p in ("P01", "P02"):
        plan = plan_session(DEMO, participant=p, session=2, out_dir=None)
        assert j["schedules"][p] == json.loads(json.dumps(page_schedule(plan)))
        assert j["config_sha256"] == plan.config_sha256
    assert j["schedules"]["P01"] != j["schedules"]["P02"]  # each participant's own order
    assert "true_slant" not in json.dumps(study) and "normal" not in json.dumps(j)
    # the stand-in imports it as JATOS's importer does; the same export gives the same bytes
    # (the study's UUIDs follow from the experiment, so JATOS updates the study it has)
    read_archive(jzip)
    first = jzip.read_bytes()
    assert run("export-web", str(DEMO), "--out", str(tmp_path / "a"), "--jatos",
               "--participants", "P01,P02", "--session", "2")[0] == 0  # fmt: skip
    assert jzip.read_bytes() == first


def test_export_jatos_refuses_bad_participants_and_archives_jatos_would_refuse(tmp_path) -> None:
    for extra, why in ((["--jatos"], "needs --participants"),
                       (["--jatos", "--participants", "P-1"], "letters and digits"),
                       (["--jatos", "--participants", "P1,P1"], "listed twice"),
                       (["--participants", "P1"], "goes with --jatos")):  # fmt: skip
        code, _, err = run("export-web", str(DEMO), "--out", str(tmp_path / "x"), *extra)
        assert code == 2 and why in err, (extra, err)
    code, _, err = run("export-web", str(ROOT / "experiments" / "stereo.yaml"), "--out",
                       str(tmp_path / "x"), "--jatos", "--participants", "P1")  # fmt: skip
    assert code == 2 and "display.stereo" in err
    assert not (tmp_path / "x").exists()
    good = export_jatos(DEMO, tmp_path, ["P1"], 1)
    with zipfile.ZipFile(good) as z:
        parts = {n: z.read(n) for n in z.namelist()}

    def archive(name: str, files: dict[str, bytes]) -> Path:
        path = tmp_path / name
        with zipfile.ZipFile(path, "w") as z:
            for n, b in files.items():
                z.writestr(n, b)
        return path

    jas = json.loads(parts["quadprobe_demo.jas"])
    old = dict(parts, **{"quadprobe_demo.jas": json.dumps({**jas, "version": "4"}).encode()})
    two = dict(parts, **{"other/x.html": b""})
    no_html = {n: b for n, b in parts.items() if not n.endswith("index.html")}
    for name, files, why in (("old.jzip", old, "serial version"), ("two.jzip", two, "folders"),
                             ("html.jzip", no_html, "is not in the study assets")):  # fmt: skip
        with pytest.raises(ArchiveError, match=why):
            read_archive(archive(name, files))


def test_a_participant_through_jatos_records_what_simulate_records(tmp_path) -> None:
    """The page in JATOS (the stand-in): the study link names the participant, each trial is a
    line of result data, the study session data hold the next trial, the run ends as finished;
    `import-jatos` of JATOS's results archive gives the CSV that `simulate` of the same
    participant and seed gives, in every column but the times, and `analyze` reads it."""
    from quadprobe.config import build_experiment
    from quadprobe.web.browser import chromium

    jzip = export_jatos(DEMO, tmp_path, ["P01", "P02"], 1)
    jatos = Jatos(jzip, tmp_path / "results")
    _, probes = build_experiment(DEMO)
    try:
        with chromium() as browser:
            page = open_participant(browser, jatos.link("P02"))
            scale = answer_trials(page, probes, SimulatedObserver(noise_deg=5.0, seed=7))
    finally:
        jatos.stop()
    (run_,) = jatos.standin.runs.values()
    assert run_.state == "FINISHED" and run_.query == {"participant": "P02"}
    assert json.loads(run_.session_data)["quadprobe"]["next"] == 14
    assert jatos.standin.lines() == 14 + 2  # the trials, the checks and the geometry
    archive = jatos.standin.export_results(tmp_path / "jatos_results.zip")
    code, out, err = run("import-jatos", str(archive), "--experiment", str(DEMO), "--out-dir",
                         str(tmp_path / "data"))  # fmt: skip
    assert code == 0, err
    assert "P02 session 1: 14 trials recorded, 0 repeats ignored, 2 page reports" in out
    assert matches_simulate(DEMO, "P02", tmp_path / "data", tmp_path / "sim", "--noise-deg",
                            "5", "--seed", "7", "--pointer-scale", repr(scale)) == 14  # fmt: skip
    sidecar = json.loads(next((tmp_path / "data").glob("sub-P02*.json")).read_text())
    reports = {r["kind"]: r for r in sidecar["starts"][-1]["browser_reports"]}
    assert all(r["pass"] for r in reports["checks"]["scenes"].values())
    assert reports["geometry"]["scale"] == scale
    assert reports["geometry"]["jatos"]["study_result_id"] == str(run_.id)
    assert sidecar["status"] == "completed" and len(sidecar["starts"][-1]["trial_frames"]) == 14
    csv_path = str(next((tmp_path / "data").glob("*.csv")))
    code, _, err = run("analyze", csv_path, "--out", str(tmp_path / "analysis"))
    assert code == 0, err


def _lines(participant: str, trials: list[dict], *, sha: str, session: int = 1) -> str:
    """Result data as the page writes them: a report line, then one line per trial."""
    base = {"quadprobe": "trial", "format": LINE_FORMAT, "experiment": "demo",
            "config_sha256": sha, "participant": participant, "session": session,
            "load": "L1"}  # fmt: skip
    out = [json.dumps({**base, "quadprobe": "report", "seq": 0,
                       "report": {"kind": "checks", "scenes": {}}})]  # fmt: skip
    for k, t in enumerate(trials):
        body = {"trial_index": t["index"], "probe_id": t["probe_id"], "stimulus_onset_s": 1.0,
                "response_shown_s": 1.6, "response_s": 2.5 + k, "frames_dropped": 0,
                "events": [["drag", 12.5, -3.0], ["key", "space", False]]}  # fmt: skip
        out.append(json.dumps({**base, "seq": k + 1, "trial": body}))
    return "\n".join(out) + "\n"


def test_import_reads_each_jatos_export_and_takes_each_trial_once(tmp_path) -> None:
    """The results archive, its unpacked folder and the plain-text export; lines split over
    component results (a reload) and a repeat (an answer lost) are taken once; importing again
    adds nothing; a trial sent again with other content, one out of the schedule, a line that
    is not JSON and one from another text of the experiment are each reported."""
    plan = plan_session(DEMO, participant="P01", session=1, out_dir=None)
    trials = page_schedule(plan)
    text = _lines("P01", trials, sha=plan.config_sha256).splitlines(keepends=True)
    # trials 0-5 in the first component result, 5 (its answer lost) to 13 after a reload
    parts = {"study_result_3/comp-result_7/data.txt": "".join(text[:7]),
             "study_result_3/comp-result_9/data.txt": "".join(text[6:])}  # fmt: skip
    folder = tmp_path / "unpacked"
    for name, body in parts.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(body)
    archive = tmp_path / "results.jrzip"
    with zipfile.ZipFile(archive, "w") as z:
        for name, body in parts.items():
            z.writestr(name, body)
        z.writestr("metadata.json", "{}")
    plain = tmp_path / "results.txt"
    plain.write_text("".join(parts.values()))
    for k, source in enumerate((archive, folder, plain)):
        s = import_results(source, DEMO, tmp_path / f"d{k}")
        assert s.sessions == {"P01/1": {"lines": 16, "recorded": 14, "duplicate": 1,
                                        "reports": 1}}, source  # fmt: skip
        assert s.refused == s.conflicts == [] and s.skipped_lines == 0
        assert stored_once(tmp_path / f"d{k}", 14) == {"sessions": 1, "lost": 0, "duplicated": 0}
    again = import_results(archive, DEMO, tmp_path / "d0")
    assert again.sessions["P01/1"] == {"lines": 16, "recorded": 0, "duplicate": 15, "reports": 0}
    sidecar = json.loads(next((tmp_path / "d0").glob("sub-P01*.json")).read_text())
    assert sum(len(s.get("browser_reports", [])) for s in sidecar["starts"]) == 1
    # what is reported, and the exit status that says so
    changed = json.loads(text[3])
    changed["trial"]["response_s"] = 99.0
    ahead = json.loads(text[14])
    ahead["trial"]["trial_index"] = 40
    bad = tmp_path / "bad.txt"
    odd = [json.dumps({**json.loads(text[1]), "trial": 5}),
           json.dumps({**json.loads(text[1]), "quadprobe": "other"})]  # fmt: skip
    bad.write_text("".join(text[:6]) + json.dumps(changed) + "\n{torn\n" + json.dumps(ahead)
                   + "\n" + "\n".join(odd) + "\n")  # fmt: skip
    with open(bad, "ab") as f:
        f.write(b"\xff\xfe not UTF-8\n")  # a byte JATOS would not hold: read, then skipped
    code, out, err = run("import-jatos", str(bad), "--experiment", str(DEMO), "--out-dir",
                         str(tmp_path / "bad"))  # fmt: skip
    assert code == 1 and "P01 session 1: 5 trials recorded, 1 repeats ignored" in out
    assert "trial 2 sent again with other content" in err
    assert "trial 40: the schedule has trials 0 to 13" in err
    assert err.count("not a trial or a report line") == 2 and "2 lines were not JSON" in err
    edited = tmp_path / "edited.yaml"
    edited.write_text(DEMO.read_text() + "\n# edited\n")
    code, _, err = run("import-jatos", str(archive), "--experiment", str(edited), "--out-dir",
                       str(tmp_path / "e"))  # fmt: skip
    assert code == 2 and "exported from another text of the experiment" in err
    assert not list(tmp_path.glob("e/*.csv"))
    code, _, err = run("import-jatos", str(tmp_path / "none"), "--experiment", str(DEMO),
                       "--out-dir", str(tmp_path / "n"))  # fmt: skip
    assert code == 2 and "no such file" in err


def test_the_page_in_jatos_refuses_a_link_without_its_participant(tmp_path) -> None:
    """A study link that names no participant, or one not exported: no trial runs, the page
    says why, the result data say so, and `import-jatos` lists them without making a session."""
    from quadprobe.web.browser import chromium

    jzip = export_jatos(DEMO, tmp_path, ["P01"], 1)
    jatos = Jatos(jzip, tmp_path / "results")
    texts = []
    try:
        with chromium() as browser:
            for who in (None, "P77"):
                page = browser.new_page()
                page.goto(jatos.link(who))
                page.wait_for_function("window.quadprobeState && "
                                       "window.quadprobeState.step === 'refused'")  # fmt: skip
                texts.append(page.inner_text("#page"))
                page.close()
    finally:
        jatos.stop()
    assert "names no participant" in texts[0] and "P77 is not in this study" in texts[1]
    s = import_results(tmp_path / "results", DEMO, tmp_path / "data")
    assert s.sessions == {} and list(s.unstarted) == ["P77/1"]
    assert "not in this study" in s.unstarted["P77/1"][0]
    assert len(s.refused) == 1 and "no participant" in s.refused[0]
    assert not list(tmp_path.glob("data/*.csv"))


def test_the_standin_follows_jatos_rules_for_reloads_and_ended_runs(tmp_path) -> None:
    from starlette.testclient import TestClient

    jzip = export_jatos(DEMO, tmp_path, ["P01"], 1)
    standin = JatosStandIn(jzip, tmp_path / "results")
    comp = standin.component["uuid"]
    with TestClient(make_standin_app(standin)) as client:
        r = client.get(f"/publix/{STUDY_CODE}?participant=P01", follow_redirects=False)
        assert r.status_code == 303
        start = r.headers["location"]
        sr = start.split("/")[2]
        assert client.get(start).text.startswith("<!doctype html>")
        init = client.get(f"/publix/{sr}/{comp}/initData").json()
        assert init["urlQueryParameters"] == {"participant": "P01"}
        assert json.loads(init["studySessionData"]) == {}
        assert client.post(f"/publix/{sr}/{comp}/resultData", content="a\n").status_code == 200
        client.post(f"/publix/{sr}/studySessionData", content='{"quadprobe": {"next": 1}}')
        assert client.get(start).status_code == 200  # a reload: a new component result
        client.post(f"/publix/{sr}/{comp}/resultData", content="b\n")
        init = client.get(f"/publix/{sr}/{comp}/initData").json()
        assert json.loads(init["studySessionData"]) == {"quadprobe": {"next": 1}}
        assert "window.jatos" in client.get(f"/publix/{sr}/{comp}/jatos.js").text
        assert client.get(f"/publix/{sr}/{comp}/../../x").status_code == 404
        client.get(f"/publix/{sr}/end?successful=true")
        assert client.post(f"/publix/{sr}/{comp}/resultData", content="c\n").status_code == 403
        assert client.get(start).status_code == 403  # an ended run does not start again
    (run_,) = standin.runs.values()
    assert run_.state == "FINISHED"
    assert [(c.state, c.data.read_text()) for c in run_.components] == [
        ("RELOADED", "a\n"), ("FINISHED", "b\n")]  # fmt: skip
    standin.component["reloadable"] = False  # as a component JATOS may not reload
    with TestClient(make_standin_app(standin)) as client:
        start = client.get(f"/publix/{STUDY_CODE}", follow_redirects=False).headers["location"]
        client.get(start)
        assert client.get(start).status_code == 403
    assert list(standin.runs.values())[-1].state == "FAIL"


def test_jatos_drill_and_an_outage_longer_than_jatos_js_retries(tmp_path) -> None:
    """Quick variant of the JATOS drill (`bench --study web` runs 20 sessions): 3 sessions whose
    result data and study session data sends are dropped 10 % of the time (half before JATOS,
    half with the answer lost after it stored them) and whose tab is closed at a random trial
    and reopened: after `import-jatos`, every trial stored once. Then a session whose sends all
    fail for 9 s, longer than jatos.js's own retries (5, a second apart): the page sends the
    trial again when jatos.js gives up, and nothing is lost."""
    from quadprobe.config import build_experiment
    from quadprobe.web.browser import chromium

    exp_path = tmp_path / "drill.yaml"
    exp_path.write_text(DRILL_EXPERIMENT)
    ids = ["J1", "J2", "J3", "J4"]
    jatos = Jatos(export_jatos(exp_path, tmp_path, ids, 1), tmp_path / "results")
    _, probes = build_experiment(exp_path)
    try:
        with chromium() as browser:
            report = drill(browser, jatos.link, ids[:3], probes, drop_rate=0.1, seed=5,
                           sends=JATOS_SENDS)  # fmt: skip
            context = browser.new_context(viewport={"width": 1280, "height": 800},
                                          device_scale_factor=1)  # fmt: skip
            outage = {"from": None, "failed": 0}

            def down(route, request) -> None:
                if '"quadprobe":"trial"' in (request.post_data or "") and outage["from"] is None:
                    outage["from"] = time.monotonic()
                if outage["from"] is not None and time.monotonic() - outage["from"] < 9.0:
                    outage["failed"] += 1
                    route.abort()
                    return
                route.continue_()

            context.route("**/resultData", down)
            page = context.new_page()
            page.goto(jatos.link("J4"))
            take_geometry(page, card_css=100, blind_css=112.0)
            answer_trials(page, probes, SimulatedObserver(noise_deg=5.0, seed=7))
            retries = page.evaluate("window.quadprobeState.retries")
            context.close()
    finally:
        jatos.stop()
    assert sum(report["dropped"].values()) > 0
    assert outage["failed"] >= 6 and retries >= 1  # jatos.js gave up at least once
    s = import_results(tmp_path / "results", exp_path, tmp_path / "data")
    assert s.refused == s.conflicts == []
    assert stored_once(tmp_path / "data", 14) == {"sessions": 4, "lost": 0, "duplicated": 0}
    for p in ids[:3]:
        runs = [r for r in jatos.standin.runs.values() if r.query.get("participant") == p]
        assert len(runs) == 1 and len(runs[0].components) == 2  # the reopened tab: a reload
        assert runs[0].state == "FINISHED"

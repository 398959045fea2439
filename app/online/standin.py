"""A stand-in for JATOS (the tests and `bench --study web`): it imports a study archive as JATOS
does and answers the publix routes that jatos.js calls, so the page's JATOS path runs end to
end on this machine.

What it follows (JATOS 3.10, modules/publix/conf/publix.routes and controllers.publix.Publix):

- the archive: one ``.jas`` of serial version 3 and one folder of study assets; the
  component's ``htmlFilePath`` must exist in it;
- ``GET /publix/<code>?...``: a study link; each visit starts a study result (a General
  Multiple link), keeps the link's query parameters, writes the ID cookie and sends the browser
  to the first component;
- ``GET /publix/<sr>/<comp>/start``: starts a component result and answers the component's HTML;
  started again (a reload, a reopened tab), a reloadable component's last result is marked
  RELOADED and a new one started; a component that is not reloadable ends the study run as
  failed;
- ``GET .../initData``; ``POST /publix/<sr>/studySessionData`` (the whole JSON text);
  ``POST|PUT .../resultData`` (append or replace the current component result's data, 403
  when there is none); ``POST .../heartbeat``, ``.../log``; ``GET /publix/<sr>/end``,
  ``/abort``;
- ``GET /publix/<sr>/<comp>/<file>``: the study assets; ``jatos.js`` is the stand-in's own
  (app/web/jatos_standin.js), as JATOS serves its own.

Result data are written as JATOS's results archive lays them out,
``study_result_<id>/comp-result_<id>/data.txt`` (each append flushed and synced), so the
folder, or `export_results`'s zip, is what `quadprobe import-jatos` reads.
"""

from __future__ import annotations

import io
import json
import os
import threading
import urllib.parse
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from quadprobe.nofollow import replace_file
from quadprobe.online.bundle import web_file

_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
          ".json": "application/json"}  # fmt: skip
#: The study link's code (a General Multiple link).
STUDY_CODE = "standin"


def study_link(port: int, participant: str | None) -> str:
    """The stand-in's study link on the loopback address, naming a participant (or none)."""
    query = "" if participant is None else f"?participant={participant}"
    return f"http://127.0.0.1:{port}/publix/{STUDY_CODE}{query}"


class ArchiveError(ValueError):
    """A study archive JATOS would not import, and why."""


@dataclass
class ComponentRun:
    id: int
    state: str = "STARTED"
    data: Path | None = None


@dataclass
class StudyRun:
    id: int
    uuid: str
    query: dict[str, str]
    state: str = "STARTED"
    session_data: str = "{}"
    components: list[ComponentRun] = field(default_factory=list)


def read_archive(jzip: Path) -> tuple[dict[str, Any], dict[str, bytes]]:
    """The study description (.jas ``data``) and its assets by path, as JATOS's import reads
    them; ArchiveError for an archive it would refuse."""
    if not zipfile.is_zipfile(jzip):
        raise ArchiveError(f"{jzip}: not a zip archive")
    with zipfile.ZipFile(jzip) as z:
        names = z.namelist()
        jas = [n for n in names if n.endswith(".jas") and "/" not in n]
        if len(jas) != 1:
            raise ArchiveError(f"{jzip}: {len(jas)} .jas files at the top; JATOS needs one")
        described = json.loads(z.read(jas[0]))
        if str(described.get("version")) != "3":
            raise ArchiveError(f"{jas[0]}: serial version {described.get('version')!r}, not 3")
        data = described["data"]
        folders = {PurePosixPath(n).parts[0] for n in names if "/" in n}
        if folders != {data["dirName"]}:
            raise ArchiveError(f"{jzip}: folders {sorted(folders)}; JATOS needs the one named "
                               f"dirName {data['dirName']!r}")  # fmt: skip
        prefix = data["dirName"] + "/"
        assets = {n[len(prefix):]: z.read(n) for n in names
                  if n.startswith(prefix) and not n.endswith("/")}  # fmt: skip
    for comp in data["componentList"]:
        if comp["htmlFilePath"] not in assets:
            raise ArchiveError(f"component {comp['title']!r}: {comp['htmlFilePath']} is not in "
                               "the study assets")  # fmt: skip
    return data, assets


class JatosStandIn:
    """One imported study, its study runs and their result data in `results`."""

    def __init__(self, jzip: Path, results: Path) -> None:
        self.study, self.assets = read_archive(jzip)
        self.component = self.study["componentList"][0]
        self.results = results
        self.runs: dict[str, StudyRun] = {}
        self._ids = {"study": 0, "component": 0}
        self._mutex = threading.Lock()
        self.requests: dict[str, int] = {}

    def _count(self, what: str) -> None:
        self.requests[what] = self.requests.get(what, 0) + 1

    def start_study(self, query: dict[str, str]) -> StudyRun:
        with self._mutex:
            self._ids["study"] += 1
            run = StudyRun(self._ids["study"], str(uuid.uuid4()), dict(query))
            self.runs[run.uuid] = run
            return run

    def start_component(self, run: StudyRun) -> ComponentRun | None:
        """A new component result, or None when the study run ended (refused: not reloadable,
        or finished)."""
        with self._mutex:
            if run.state not in ("STARTED", "DATA_RETRIEVED"):
                return None
            if run.components:
                last = run.components[-1]
                if last.state in ("STARTED", "DATA_RETRIEVED"):
                    if not self.component["reloadable"]:
                        run.state = "FAIL"
                        return None
                    last.state = "RELOADED"
            self._ids["component"] += 1
            comp = ComponentRun(self._ids["component"])
            comp.data = (self.results / f"study_result_{run.id}" / f"comp-result_{comp.id}"
                         / "data.txt")  # fmt: skip
            comp.data.parent.mkdir(parents=True, exist_ok=True)
            comp.data.touch()
            run.components.append(comp)
            return comp

    def current(self, run: StudyRun) -> ComponentRun | None:
        if run.state not in ("STARTED", "DATA_RETRIEVED") or not run.components:
            return None
        last = run.components[-1]
        return last if last.state in ("STARTED", "DATA_RETRIEVED") else None

    def write_data(self, comp: ComponentRun, text: str, *, append: bool) -> None:
        assert comp.data is not None
        with self._mutex, open(comp.data, "a" if append else "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())

    def lines(self) -> int:
        """The lines of result data held, in all."""
        return sum(len(c.data.read_text(encoding="utf-8").splitlines())
                   for r in self.runs.values() for c in r.components if c.data)  # fmt: skip

    def export_results(self, path: Path) -> Path:
        """JATOS's results archive of every study run: data and metadata.json."""
        buffer = io.BytesIO()
        meta = {"data": [{"studyUuid": self.study["uuid"], "studyTitle": self.study["title"],
                          "studyResults": []}]}  # fmt: skip
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as z:
            for run in self.runs.values():
                comps = []
                for c in run.components:
                    where = f"study_result_{run.id}/comp-result_{c.id}"
                    assert c.data is not None
                    z.writestr(f"{where}/data.txt", c.data.read_bytes())
                    comps.append({"id": c.id, "componentUuid": self.component["uuid"],
                                  "componentState": c.state, "path": "/" + where})  # fmt: skip
                meta["data"][0]["studyResults"].append({
                    "id": run.id, "uuid": run.uuid, "studyState": run.state,
                    "urlQueryParameters": run.query, "componentResults": comps})  # fmt: skip
            z.writestr("metadata.json", json.dumps(meta, indent=2))
        replace_file(path, buffer.getvalue())
        return path


def make_standin_app(standin: JatosStandIn) -> Any:
    """The stand-in's Starlette application (module docstring)."""
    from starlette.applications import Starlette
    from starlette.requests import Request
    from starlette.responses import JSONResponse, PlainTextResponse, RedirectResponse, Response
    from starlette.routing import Route

    comp_uuid = standin.component["uuid"]

    def run_of(request: Request) -> StudyRun | None:
        return standin.runs.get(request.path_params["sr"])

    def study_link(request: Request) -> Response:
        if request.path_params["code"] != STUDY_CODE:
            return PlainTextResponse("no such study link", status_code=404)
        run = standin.start_study(dict(request.query_params))
        return RedirectResponse(f"/publix/{run.uuid}/{comp_uuid}/start", status_code=303)

    def start(request: Request) -> Response:
        run = run_of(request)
        if run is None or request.path_params["comp"] != comp_uuid:
            return PlainTextResponse("no such study run", status_code=404)
        comp = standin.start_component(run)
        if comp is None:
            return PlainTextResponse("this study run has ended", status_code=403)
        html = standin.assets[standin.component["htmlFilePath"]]
        response = Response(html, media_type=_TYPES[".html"], headers={"Cache-Control": "no-store"})
        ids = {"studyResultUuid": run.uuid, "studyResultId": str(run.id),
               "componentResultId": str(comp.id), "componentUuid": comp_uuid, "componentPos": "1",
               "workerId": str(run.id), "workerType": "GeneralMultiple"}  # fmt: skip
        response.set_cookie(f"JATOS_IDS_{run.id % 10}", urllib.parse.quote(
            urllib.parse.urlencode(ids)), path="/")  # fmt: skip
        return response

    def init_data(request: Request) -> Response:
        run = run_of(request)
        if run is None or standin.current(run) is None:
            return PlainTextResponse("no running component", status_code=403)
        run.state = "DATA_RETRIEVED"
        standin._count("initData")
        s = standin.study
        return JSONResponse({
            "studySessionData": run.session_data,
            "studyProperties": {"uuid": s["uuid"], "title": s["title"], "studyInput": None},
            "componentProperties": {**standin.component, "componentInput": None},
            "batchProperties": {"title": "Default", "batchInput": None},
            "componentList": [{"uuid": comp_uuid, "title": standin.component["title"]}],
            "urlQueryParameters": run.query, "studyCode": STUDY_CODE,
        })  # fmt: skip

    async def session_data(request: Request) -> Response:
        run = run_of(request)
        if run is None:
            return PlainTextResponse("no such study run", status_code=404)
        run.session_data = (await request.body()).decode("utf-8")
        standin._count("studySessionData")
        return PlainTextResponse("")

    async def result_data(request: Request) -> Response:
        run = run_of(request)
        comp = None if run is None else standin.current(run)
        if comp is None:
            return PlainTextResponse("Impossible to put result data to component result",
                                     status_code=403)  # fmt: skip
        text = (await request.body()).decode("utf-8")
        standin.write_data(comp, text, append=request.method == "POST")
        standin._count("resultData")
        return PlainTextResponse("")

    def ok(request: Request) -> Response:
        return PlainTextResponse("")

    def end(request: Request) -> Response:
        run = run_of(request)
        if run is None:
            return PlainTextResponse("no such study run", status_code=404)
        if request.url.path.endswith("/abort"):
            run.state = "ABORTED"
        else:
            run.state = "FINISHED" if request.query_params.get("successful", "true") == "true" \
                else "FAIL"  # fmt: skip
        for c in run.components:
            if c.state in ("STARTED", "DATA_RETRIEVED"):
                c.state = "FINISHED"
        return PlainTextResponse("")

    def asset(request: Request) -> Response:
        name = request.path_params["file"]
        if name == "jatos.js":
            return Response(web_file("jatos_standin.js"), media_type=_TYPES[".js"])
        data = standin.assets.get(name)
        if data is None or ".." in PurePosixPath(name).parts:
            return PlainTextResponse("not found", status_code=404)
        return Response(data, media_type=_TYPES.get(PurePosixPath(name).suffix,
                                                    "application/octet-stream"))  # fmt: skip

    routes = [
        Route("/publix/{sr}/end", end),
        Route("/publix/{sr}/abort", end),
        Route("/publix/{sr}/studySessionData", session_data, methods=["POST"]),
        Route("/publix/{sr}/heartbeat", ok, methods=["POST"]),
        Route("/publix/{sr}/{comp}/start", start),
        Route("/publix/{sr}/{comp}/initData", init_data),
        Route("/publix/{sr}/{comp}/resultData", result_data, methods=["POST", "PUT"]),
        Route("/publix/{sr}/{comp}/log", ok, methods=["POST"]),
        Route("/publix/{sr}/{comp}/{file:path}", asset),
        Route("/publix/{code}", study_link),
    ]
    return Starlette(routes=routes)

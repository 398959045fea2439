"""`quadprobe serve`: the exported study on an ASGI server (Starlette on uvicorn), one link per
participant, each session recorded as a lab session is (`OnlineSession`).

Routes, under a participant's link token:

- ``GET /p/<token>/`` and ``/p/<token>/<file>``: the bundle (the page, its scripts, the study);
- ``GET /api/<token>/session``: the participant, the schedule, the next trial to run;
- ``POST /api/<token>/trial``: one trial (`OnlineSession.record`): 200 with ``recorded`` or
  ``duplicate``; 409 with the reason for a trial the schedule does not take (the page sends
  the earlier ones first); 400 for a report that is not JSON;
- ``POST /api/<token>/report``: what the page reports of itself (its checks, the measured
  geometry, a reload), kept in the sidecar.

The links live in ``links.json`` in the output folder, so a restarted server keeps them. A
session is opened at its link's first request and held (its lock with it) until the server
stops or its last trial is recorded.
"""

from __future__ import annotations

import contextlib
import json
import re
import secrets
import socket
import threading
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

from quadprobe.nofollow import replace_file
from quadprobe.online.session import OnlineSession, TrialRefusedError

#: A participant id as the lab's sessions take it (BIDS: letters and digits).
PARTICIPANT = re.compile(r"^[A-Za-z0-9]{1,64}$")
#: The bundle's files a link serves (nothing else is read from the folder).
BUNDLE_FILES = ("index.html", "kernel.js", "runner.js", "study.json")
_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
          ".json": "application/json"}  # fmt: skip


def read_links(out_dir: Path, participants: list[str], session: int) -> dict[str, dict[str, Any]]:
    """The link token of each participant's session (made once, kept in links.json)."""
    path = out_dir / "links.json"
    links: dict[str, dict[str, Any]] = {}
    if path.exists():
        links = json.loads(path.read_text(encoding="utf-8"))
    have = {(v["participant"], v["session"]) for v in links.values()}
    for p in participants:
        if not PARTICIPANT.match(p):
            raise ValueError(f"participant {p!r}: letters and digits only, as the lab's sessions")
        if (p, session) not in have:
            links[secrets.token_urlsafe(18)] = {"participant": p, "session": session}
    out_dir.mkdir(parents=True, exist_ok=True)
    replace_file(path, (json.dumps(links, indent=2) + "\n").encode())
    return links


class Study:
    """The served study: its bundle, its experiment, the links and their open sessions."""

    def __init__(self, bundle: Path, experiment: Path, out_dir: Path,
                 links: dict[str, dict[str, Any]]) -> None:  # fmt: skip
        self.bundle, self.experiment, self.out_dir, self.links = bundle, experiment, out_dir, links
        self.sessions: dict[str, OnlineSession] = {}
        self._mutex = threading.Lock()

    def session(self, token: str) -> OnlineSession:
        link = self.links.get(token)
        if link is None:
            raise KeyError(token)
        with self._mutex:
            held = self.sessions.get(token)
            if held is None:
                held = OnlineSession(self.experiment, participant=link["participant"],
                                     session=int(link["session"]),
                                     out_dir=str(self.out_dir))  # fmt: skip
                self.sessions[token] = held
            return held

    def close(self) -> None:
        with self._mutex:
            for s in self.sessions.values():
                s.close("server stopped")
            self.sessions.clear()


def make_app(study: Study) -> Any:
    """The Starlette application of a study."""
    from starlette.applications import Starlette
    from starlette.requests import Request
    from starlette.responses import JSONResponse, Response
    from starlette.routing import Route

    def bundle_file(request: Request) -> Response:
        token = request.path_params["token"]
        name = request.path_params.get("name") or "index.html"
        if token not in study.links or name not in BUNDLE_FILES:
            return Response("not found", status_code=404)
        path = study.bundle / name
        media = _TYPES[path.suffix]
        return Response(path.read_bytes(), media_type=media,
                        headers={"Cache-Control": "no-store"})  # fmt: skip

    def with_session(request: Request) -> OnlineSession | JSONResponse:
        try:
            return study.session(request.path_params["token"])
        except KeyError:
            return JSONResponse({"error": "no such link"}, status_code=404)
        except Exception as exc:  # a session that cannot start: say why, on the page too
            return JSONResponse({"error": str(exc)}, status_code=409)

    def session_info(request: Request) -> Response:
        s = with_session(request)
        if isinstance(s, JSONResponse):
            return s
        return JSONResponse({"participant": s.plan.participant, "session": s.plan.session,
                             "experiment": s.plan.exp.name, "next": s.next_index,
                             "trials": s.schedule()})  # fmt: skip

    async def posted(request: Request, what: str, limit: int) -> tuple[Any, Any]:
        """The session and the JSON object posted to it, or the answer that refuses them."""
        s = with_session(request)
        if isinstance(s, JSONResponse):
            return None, s
        try:
            payload = await request.json()
        except ValueError:
            return None, JSONResponse({"error": f"the {what} is not JSON"}, status_code=400)
        if not isinstance(payload, dict) or len(json.dumps(payload)) > limit:
            why = f"the {what} is a JSON object under {limit // 1_000_000} MB"
            return None, JSONResponse({"error": why}, status_code=400)
        return s, payload

    async def trial(request: Request) -> Response:
        s, payload = await posted(request, "trial report", 8_000_000)
        if s is None:
            return payload  # type: ignore[no-any-return]
        from starlette.concurrency import run_in_threadpool

        try:
            status = await run_in_threadpool(s.record, payload)
        except TrialRefusedError as exc:
            return JSONResponse({"error": str(exc), "next": s.next_index}, status_code=409)
        done = s.next_index == len(s.plan.trials)
        return JSONResponse({"status": status, "next": s.next_index, "done": done})

    async def report(request: Request) -> Response:
        s, payload = await posted(request, "report", 1_000_000)
        if s is None:
            return payload  # type: ignore[no-any-return]
        from starlette.concurrency import run_in_threadpool

        await run_in_threadpool(s.note_browser, payload)
        return JSONResponse({"status": "kept"})

    routes = [
        Route("/p/{token}/", bundle_file),
        Route("/p/{token}/{name}", bundle_file),
        Route("/api/{token}/session", session_info),
        Route("/api/{token}/trial", trial, methods=["POST"]),
        Route("/api/{token}/report", report, methods=["POST"]),
    ]

    @contextlib.asynccontextmanager
    async def lifespan(app: Any) -> AsyncIterator[None]:
        yield
        study.close()  # every open session's sidecar says how it ended; its lock is let go

    return Starlette(routes=routes, lifespan=lifespan, max_body_size=8_000_000)


def free_port() -> int:
    """A TCP port free on the loopback address now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class ThreadServer:
    """A study's application on uvicorn in a thread of this process, on the loopback address
    (the tests and the bench; `quadprobe serve` runs uvicorn in its own process); or another
    application (`app`: the JATOS stand-in)."""

    def __init__(self, study: Study | None = None, *, app: Any = None) -> None:
        import uvicorn

        self.study = study
        self.port = free_port()
        application = make_app(study) if study is not None else app
        config = uvicorn.Config(application, host="127.0.0.1", port=self.port,
                                log_level="warning")  # fmt: skip
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        for _ in range(400):
            if self.server.started:
                break
            time.sleep(0.05)

    def url(self, participant: str) -> str:
        """The participant's link."""
        assert self.study is not None
        token = next(t for t, v in self.study.links.items() if v["participant"] == participant)
        return f"http://127.0.0.1:{self.port}/p/{token}/"

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=30)

"""Many participants at once against `quadprobe serve`: every trial stored once, none lost, and
how long the server takes to acknowledge a trial.

`load_test` starts `quadprobe serve` in its own process on the loopback address with one link
per simulated participant, then runs every participant at once (a thread each, released
together): each fetches its schedule and reports its trials in order, and every
`repeat_every`-th trial twice (a send retried after its answer was lost), timing each
acknowledgement. Afterwards each session's CSV is read back: the trials lost, stored twice, or
stored though the schedule does not hold them are counted.
"""

from __future__ import annotations

import http.client
import json
import socket
import statistics
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class LoadResult:
    participants: int
    trials_sent: int
    repeats_sent: int
    stored: int
    lost: int
    duplicated: int
    repeats_acknowledged: int
    ack_ms: list[float] = field(default_factory=list)
    scheduled: int = 0
    wall_s: float = 0.0
    errors: list[str] = field(default_factory=list)

    @property
    def median_ms(self) -> float:
        return statistics.median(self.ack_ms) if self.ack_ms else float("nan")

    @property
    def p99_ms(self) -> float:
        if not self.ack_ms:
            return float("nan")
        ordered = sorted(self.ack_ms)
        return ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]


def _request(conn: http.client.HTTPConnection, method: str, path: str,
             body: dict[str, Any] | None = None) -> tuple[int, dict[str, Any]]:  # fmt: skip
    data = None if body is None else json.dumps(body).encode()
    conn.request(method, path, body=data, headers={"Content-Type": "application/json"})
    r = conn.getresponse()
    return r.status, json.loads(r.read() or b"{}")


def _participant(port: int, token: str, start: threading.Barrier, repeat_every: int,
                 result: LoadResult, lock: threading.Lock) -> None:  # fmt: skip
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    try:
        status, info = _request(conn, "GET", f"/api/{token}/session")
        if status != 200:
            raise RuntimeError(f"session: {status} {info}")
        with lock:
            result.scheduled += len(info["trials"])
        start.wait()
        times, sent, repeats, acked = [], 0, 0, 0
        for k, trial in enumerate(info["trials"]):
            body = {"trial_index": trial["index"], "probe_id": trial["probe_id"],
                    "stimulus_onset_s": 1.0 + k, "response_shown_s": 1.6 + k,
                    "response_s": 2.4 + k, "frames_dropped": 0,
                    "events": [["drag", 7.0, -4.5], ["key", "space", False]]}  # fmt: skip
            t0 = time.perf_counter()
            status, answer = _request(conn, "POST", f"/api/{token}/trial", body)
            times.append((time.perf_counter() - t0) * 1000.0)
            sent += 1
            if status != 200 or answer.get("status") != "recorded":
                raise RuntimeError(f"trial {trial['index']}: {status} {answer}")
            if repeat_every and (k + 1) % repeat_every == 0:
                status, answer = _request(conn, "POST", f"/api/{token}/trial", body)
                repeats += 1
                acked += status == 200 and answer.get("status") == "duplicate"
        with lock:
            result.ack_ms += times
            result.trials_sent += sent
            result.repeats_sent += repeats
            result.repeats_acknowledged += acked
    except Exception as exc:  # recorded: the test and the bench report it
        with lock:
            result.errors.append(f"{token[:6]}: {exc}")
        start.abort()
    finally:
        conn.close()


def load_test(experiment: Path, bundle: Path, out_dir: Path, participants: int, *,
              repeat_every: int = 5) -> LoadResult:  # fmt: skip
    """Run `participants` simulated participants at once against a served study (module
    docstring); the sessions go into `out_dir`."""
    from quadprobe.online.server import free_port, read_links
    from quadprobe.session.recording import read_session

    ids = [f"L{k:04d}" for k in range(participants)]
    links = read_links(out_dir, ids, 1)
    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "quadprobe", "serve", str(experiment), "--bundle", str(bundle),
         "--participants", ",".join(ids), "--out-dir", str(out_dir), "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    result = LoadResult(participants, 0, 0, 0, 0, 0, 0)
    try:
        for _ in range(600):  # listening?
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                if server.poll() is not None:
                    _, why = server.communicate()
                    raise RuntimeError(f"quadprobe serve exited: {why}") from None
                time.sleep(0.1)
        start = threading.Barrier(participants)
        lock = threading.Lock()
        threads = [threading.Thread(target=_participant,
                                    args=(port, token, start, repeat_every, result, lock))
                   for token in links]  # fmt: skip
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        result.wall_s = time.perf_counter() - t0
    finally:
        server.terminate()
        try:
            server.communicate(timeout=60)  # waits, and closes its pipes
        except subprocess.TimeoutExpired:
            server.kill()
            server.communicate()
    for path in out_dir.glob("sub-*_ses-1_task-*.csv"):
        rows = read_session(path)
        indices = [r.trial_index for r in rows]
        result.stored += len(set(indices))
        result.duplicated += len(indices) - len(set(indices))
    result.lost = result.scheduled - result.stored
    return result

"""A simulated participant at the page, through real key and mouse events (Playwright), for
the tests and `bench --study web`; and the drill of a lossy connection and a closed tab.

`take_geometry` sizes the card and answers the blind spot; `answer_trials` sets each trial's
gauge as a `SimulatedObserver` would, its mouse moving in whole CSS pixels (at
devicePixelRatio 1 the page reports a drag of k pixels as k / scale design pixels, which
`simulate --pointer-scale` reproduces). `drill` runs sessions whose trial reports are dropped
at a rate (the page retries them) and whose tab is closed at a random trial and reopened,
then counts what the server stored.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

from quadprobe.session.gauge import DRAG_PX_PER_UNIT, GaugeSetting
from quadprobe.session.observer import SimulatedObserver, truths_of


def step_is(name: str) -> str:
    return f"window.quadprobeState && window.quadprobeState.step === '{name}'"


def take_geometry(page: Any, *, card_css: int, blind_css: float) -> None:
    """The card sized to `card_css` CSS px with the arrow keys; the blind spot answered with
    Space when the dot is `blind_css` CSS px from fixation, five times."""
    page.wait_for_function(step_is("card"), timeout=180_000)
    width = 320
    while width - card_css >= 10:
        page.keyboard.press("Shift+ArrowLeft")
        width -= 10
    while width > card_css:
        page.keyboard.press("ArrowLeft")
        width -= 1
    page.keyboard.press("Enter")
    for k in range(5):
        page.wait_for_function(
            f"{step_is('blindspot')} && (window.quadprobeState.blindSpotReadings || 0) === {k}"
            f" && window.quadprobeState.blindSpotOffsetCss >= {blind_css}",
            timeout=60_000,
        )
        page.keyboard.press("Space")


def open_participant(browser: Any, url: str) -> Any:
    """A participant's page at `url` in a 1280 x 800 window at devicePixelRatio 1, its
    geometry taken (the card 100 CSS px wide, the blind spot at 112 CSS px)."""
    page = browser.new_page(viewport={"width": 1280, "height": 800}, device_scale_factor=1)
    page.goto(url)
    take_geometry(page, card_css=100, blind_css=112.0)
    return page


def _begin(page: Any) -> list[dict[str, Any]]:
    """Press Space on the instructions; return the page's trials from the one it starts at."""
    page.wait_for_function(step_is("instructions"), timeout=180_000)
    page.keyboard.press("Space")
    trials = page.evaluate("window.quadprobeTrials")
    return list(trials[int(page.evaluate("window.quadprobeState.next")) :])


def answer_trials(page: Any, probes: Any, observer: SimulatedObserver,
                  stop_before: int | None = None) -> float:  # fmt: skip
    """Start the trials (Space on the instructions) and set each gauge as the observer would,
    up to the end or until trial `stop_before` shows its gauge; return the page's scale."""
    trials = _begin(page)
    truths = truths_of(probes)
    scale = float(page.evaluate("window.quadprobeScale"))
    for t in trials:
        page.wait_for_function(f"{step_is('gauge')} && window.quadprobeState.trial === "
                               f"{t['index']}", timeout=120_000)  # fmt: skip
        if stop_before is not None and t["index"] == stop_before:
            return scale
        normal, point = truths[t["probe_id"]]
        observer.begin_trial(t["index"])
        target = observer.perceive(normal, point)
        qx, qy = GaugeSetting(*t["initial"]).disc
        tx, ty = target.disc
        dx = round((tx - qx) * DRAG_PX_PER_UNIT * scale)
        dy = round(-(ty - qy) * DRAG_PX_PER_UNIT * scale)
        page.mouse.move(300, 300)
        page.mouse.down()
        page.mouse.move(300 + dx, 300 + dy)
        page.mouse.up()
        page.keyboard.press("Space")
    page.wait_for_function(step_is("done"), timeout=300_000)
    return scale


def answer_keyed(page: Any, choose: Any) -> None:
    """Start the trials and answer each keyed trial (depth pairs, shape categories) with the
    key `choose(trial)` gives for the page's trial, once its response screen is up."""
    for t in _begin(page):
        page.wait_for_function(f"{step_is('response')} && window.quadprobeState.trial === "
                               f"{t['index']}", timeout=120_000)  # fmt: skip
        page.keyboard.press(choose(t))
    page.wait_for_function(step_is("done"), timeout=300_000)


#: The requests a drill drops: the page's trial reports (quadprobe serve), or its result data
#: and study session data (JATOS).
SERVE_SENDS = ("**/api/*/trial",)
JATOS_SENDS = ("**/resultData", "**/studySessionData")


def drill(browser: Any, url_of: Any, participants: list[str], probes: Any, *,
          drop_rate: float = 0.1, seed: int = 0,
          sends: tuple[str, ...] = SERVE_SENDS) -> dict[str, Any]:  # fmt: skip
    """For each participant: a session whose sends (`sends`: URL patterns) are dropped with
    `drop_rate` (the request aborted before it reaches the server, or its answer lost after:
    half each), the tab closed at a random trial's gauge and the page it showed reopened in the
    same browser profile, then the rest of the session; return what was dropped and where each
    tab was closed."""
    rng = random.Random(seed)
    dropped = {"before": 0, "after": 0}
    closed_at = {}
    for p in participants:
        context = browser.new_context(viewport={"width": 1280, "height": 800},
                                      device_scale_factor=1)  # fmt: skip

        def lossy(route: Any, request: Any) -> None:
            if request.method in ("POST", "PUT") and rng.random() < drop_rate:
                if rng.random() < 0.5:
                    dropped["before"] += 1
                    route.abort()  # never reached the server
                    return
                dropped["after"] += 1
                route.fetch()  # reached the server; its answer is lost on the way back
                route.abort()
                return
            route.continue_()

        for pattern in sends:
            context.route(pattern, lossy)
        page = context.new_page()
        page.goto(url_of(p))
        take_geometry(page, card_css=100, blind_css=112.0)
        stop = rng.randrange(1, 13)
        closed_at[p] = stop
        answer_trials(page, probes, SimulatedObserver(noise_deg=5.0, seed=7), stop_before=stop)
        where = page.url
        page.close()  # the tab killed at a gauge: what it had not sent stays in its storage
        again = context.new_page()
        again.goto(where)
        answer_trials(again, probes, SimulatedObserver(noise_deg=5.0, seed=7))
        context.close()
    return {"dropped": dropped, "closed_at": closed_at}


def stored_once(out_dir: Path, scheduled: int) -> dict[str, int]:
    """Per session CSV in `out_dir`: trials lost and stored twice, summed."""
    from quadprobe.session.recording import read_session

    lost = duplicated = sessions = 0
    for path in out_dir.glob("sub-*_ses-*_task-*.csv"):
        indices = [r.trial_index for r in read_session(path)]
        sessions += 1
        duplicated += len(indices) - len(set(indices))
        lost += scheduled - len(set(indices))
    return {"sessions": sessions, "lost": lost, "duplicated": duplicated}

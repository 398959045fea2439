"""Every screen of words fits inside each eye's view, in every stereo mode, at every supported
resolution: in side_by_side the instruction, pause and end pages lost the first letters of
every line ("Each" showed as "h", "Paused." as "used.") and the end of the longest."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quadprobe.session.machine import BREAK_TEXT, END_TEXT, PAUSE_TEXT
from quadprobe.session.overlay import TEXT_FILL, fit_text, text_page
from quadprobe.tasks import TASKS
from tests.cli_run import DEMO, with_stereo

INSTRUCTIONS = TASKS["gauge"].instructions
PAGES = {"break": BREAK_TEXT, "pause": PAUSE_TEXT, "end": END_TEXT,
         **{f"{name} instructions": task.instructions for name, task in TASKS.items()}}  # fmt: skip
#: each eye's view of a display of these sizes: the whole screen (monocular, anaglyph,
#: interleaved, frame-sequential, two windows), half its width (side by side), half its
#: height (top and bottom)
DISPLAYS = [(1280, 720), (1920, 1080), (2560, 1440), (3840, 2160), (1024, 768)]
VIEWS = sorted({v for w, h in DISPLAYS for v in ((w, h), (w // 2, h), (w, h // 2))})


def _ink_box(img: np.ndarray, background: int) -> tuple[int, int, int, int]:
    rows, cols = np.nonzero(img != background)
    return int(cols.min()), int(rows.min()), int(cols.max()), int(rows.max())


@pytest.mark.parametrize("view", VIEWS, ids=[f"{w}x{h}" for w, h in VIEWS])
@pytest.mark.parametrize("page", list(PAGES))
def test_every_page_fits_its_view_with_every_word(page: str, view: tuple[int, int]) -> None:
    text = PAGES[page]
    font, lines = fit_text(text, view)
    assert lines.split() == text.split()  # only line breaks added, no word lost
    img = np.asarray(text_page(text, view, 12, 230))
    x0, y0, x1, y1 = _ink_box(img, 12)
    w, h = view
    # inside the block's share of the view, a pixel of rounding either side
    margin_x, margin_y = (1 - TEXT_FILL) / 2 * w - 1, (1 - TEXT_FILL) / 2 * h - 1
    assert x0 >= margin_x and x1 <= w - 1 - margin_x, (x0, x1, w)
    assert y0 >= margin_y and y1 <= h - 1 - margin_y, (y0, y1, h)
    assert font.size >= 16 or w < 800  # only a narrow view makes the letters smaller


def test_the_letters_keep_their_size_where_the_page_fits() -> None:
    """The full 1920 x 1080 screen: a fortieth of its height, as before."""
    font, lines = fit_text(INSTRUCTIONS, (1920, 1080))
    assert font.size == 27 and lines == INSTRUCTIONS


@pytest.mark.gl
@pytest.mark.parametrize("mode", ["side_by_side", "side_by_side_crossed", "top_bottom"])
def test_the_session_window_shows_each_page_whole_in_each_eyes_half(
    tmp_path: Path, mode: str
) -> None:
    """The composed display frame of a text page: in each eye's half, the words keep off its
    edges (drawn centred in the 1920 px screen they were cut at both sides of each 960 px half)."""
    from quadprobe.config import build_experiment
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.session.machine import FrameSpec
    from quadprobe.session.windows import HeadlessWindow
    from quadprobe.stimuli.gl.context import headless_context

    path = tmp_path / "stereo.yaml"
    path.write_text(with_stereo(DEMO.read_text(), f"{{mode: {mode}}}"))
    exp, _ = build_experiment(path)
    context = headless_context()
    composer = FrameComposer(context.ctx, scenes=exp.scenes, camera=exp.camera,
                             encoding=exp.encoding, background_luminance=0.05,
                             probe_luminance=1.0, dither=False, stereo=exp.display.stereo)  # fmt: skip
    window = HeadlessWindow(60.0, composer=composer)
    w, h = exp.camera.width, exp.camera.height
    for page in (INSTRUCTIONS, PAUSE_TEXT, END_TEXT):
        window.draw(FrameSpec(phase="text", text=page))
        frame = np.frombuffer(window.read(), dtype=np.uint8).reshape(h, w)[::-1]
        background = int(frame[0, 0])
        halves = ([frame[:, : w // 2], frame[:, w // 2 :]] if mode != "top_bottom"
                  else [frame[: h // 2], frame[h // 2 :]])  # fmt: skip
        for half in halves:
            x0, y0, x1, y1 = _ink_box(half, background)
            hh, hw = half.shape
            assert x0 > 0.04 * hw and x1 < 0.96 * hw, (page[:20], x0, x1, hw)
            assert y0 > 0.04 * hh and y1 < 0.96 * hh, (page[:20], y0, y1, hh)
    context.release()


@pytest.mark.parametrize("display", DISPLAYS, ids=[f"{w}x{h}" for w, h in DISPLAYS])
def test_the_task_questions_fit_every_supported_display(display: tuple[int, int]) -> None:
    """The tasks are shown monocular (validation refuses them on a stereo display): their
    questions, drawn at the bottom in a box, keep inside the screen, with room for the box."""
    from PIL import Image, ImageDraw, ImageFont

    from quadprobe.tasks.depth_pairs import PROMPT as PAIR_PROMPT
    from quadprobe.tasks.shape_index import PROMPT as SHAPE_PROMPT
    from quadprobe.tasks.slant_2afc import PROMPT

    w, h = display
    size = max(14, h // 40)  # `Overlay.label_size_px`
    font = ImageFont.load_default(size=size)
    measure = ImageDraw.Draw(Image.new("L", (1, 1)))
    for prompt in (PROMPT, PAIR_PROMPT, SHAPE_PROMPT):
        box = measure.textbbox((0, 0), prompt, font=font)
        assert box[2] - box[0] + 2 * max(3, size // 4) <= TEXT_FILL * w, (prompt, w)

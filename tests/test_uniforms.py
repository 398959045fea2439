"""The kernel's uniforms are declared once (stimuli/gl/uniforms.py) and set only by name."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from quadprobe.stimuli.gl.program import Features, fragment_source
from quadprobe.stimuli.gl.uniforms import MARKER, UNIFORMS, declarations

ROOT = Path(__file__).resolve().parent.parent
SHADER = (ROOT / "stimuli" / "shaders" / "quadric.frag").read_text()
RENDERER = (ROOT / "stimuli" / "gl" / "renderer.py").read_text()


def test_the_shader_declares_no_uniform_of_its_own() -> None:
    assert MARKER in SHADER
    assert not re.search(r"^\s*uniform\s", SHADER, flags=re.M)


def test_every_uniform_the_kernel_reads_is_in_the_table_and_every_entry_is_read() -> None:
    used = set(re.findall(r"\bu_\w+", SHADER))
    assert used == {u.name for u in UNIFORMS}


WEB = "".join(p.read_text() for p in sorted((ROOT / "app" / "web").glob("*.js")))


def test_the_renderer_and_the_page_set_exactly_the_table() -> None:
    """The engine's upload sets every uniform but the one a browser's page alone knows (its
    measured scale); the page sets that one."""
    set_names = set(re.findall(r'(?:_set\(prog, |put\()"(u_\w+)"', RENDERER))
    page = set(re.findall(r'"(u_\w+)"', WEB))
    assert set_names | page == {u.name for u in UNIFORMS}
    assert page - set_names == {"u_scale"}


def test_declarations_follow_the_table_under_their_conditions() -> None:
    src = fragment_source(Features(NSURF=2, CLIP=True))
    lines = declarations()
    assert "uniform MAT3 u_clip_matrix[NSURF];" in src
    i = lines.index("uniform MAT3 u_clip_matrix[NSURF];")
    assert "#if CLIP" in lines[:i] and lines[:i][::-1].index("#if CLIP") < lines[:i][::-1].index(
        "#endif"
    )
    # the compiler's line numbers stay the file's: the line after the marker keeps its number
    body = src.split("#line 1\n", 1)[1].splitlines()
    at = SHADER.splitlines().index(MARKER)
    directive = next(ln for ln in body if ln.startswith("#line "))
    assert directive == f"#line {at + 2}"


@pytest.mark.gl
def test_setting_a_name_outside_the_table_is_an_error() -> None:
    from quadprobe.stimuli.gl.context import headless_context
    from quadprobe.stimuli.gl.program import ProgramCache
    from quadprobe.stimuli.gl.renderer import GLRenderer

    context = headless_context()
    try:
        renderer = GLRenderer(context.ctx)
        prog = ProgramCache(context.ctx).get(Features(NSURF=1))
        with pytest.raises(KeyError, match="u_ambeint"):
            renderer._set(prog, "u_ambeint", [0.1], "f4")
        renderer._set(prog, "u_clip_lo", [[0, 0, 0]], "f4")  # in the table, compiled out: skipped
    finally:
        context.release()

"""The two kernels stay mirrors: the same functions, in the same order, in GLSL and in NumPy."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHADER = ROOT / "stimuli" / "shaders" / "quadric.frag"

# What one language needs that the other has built in. GLSL has mat3 * vec3 but no way to pass
# per-surface matrices except by index (mul_A, to_local, to_eye), and computes the texture
# coordinates in a function of its own (NumPy returns them with the hit); NumPy works on
# (x, y, z) tuples of arrays, which need their own products (_matvec, _dot, _local); the light's
# direction is computed once on the CPU and is a uniform in GLSL. GLSL shades in each surface's
# local frame (the light turned there once, on the CPU) and turns only the G-buffer's normal to
# the eye frame (normal_to_eye); NumPy shades in the eye frame: the same numbers but for rounding.
# The vector towards a light at each hit (light_towards) is two lines inline in GLSL's trace.
GLSL_ONLY = {"mul_A", "to_local", "to_eye", "local_coordinates", "normal_to_eye"}
NUMPY_ONLY = {"light_direction", "light_towards"}


def glsl_functions(start: str, end: str) -> list[str]:
    """Return the functions the robust kernel defines between two banner comments, in order."""
    text = SHADER.read_text()
    section = text[text.index(start) : text.index(end)]
    return re.findall(r"^\w+ (\w+)\([^;]*?\) \{$", _without_textbook(section), flags=re.M)


def _without_textbook(section: str) -> str:
    """Drop the `#if TEXTBOOK` branches (they mirror intersect_textbook, not the kernel)."""
    kept, depth, skipping_at = [], 0, None
    for line in section.splitlines():
        directive = line.split()[0] if line.startswith("#") else ""
        if directive in ("#if", "#ifdef", "#ifndef"):
            depth += 1
            if skipping_at is None and line.split()[1:] == ["TEXTBOOK"]:
                skipping_at = depth
                continue
        elif directive == "#else" and skipping_at == depth:
            skipping_at = None
            continue
        elif directive == "#endif":
            depth -= 1
            if skipping_at is not None and depth < skipping_at:
                skipping_at = None
                continue
        if skipping_at is None:
            kept.append(line)
    return "\n".join(kept)


def numpy_functions(path: Path, start: str | None = None, end: str | None = None) -> list[str]:
    """Return the top-level functions of a module between two banner comments, in order."""
    text = path.read_text()
    lines = text.splitlines()
    lo = next(i for i, ln in enumerate(lines) if start in ln) if start else 0
    hi = next(i for i, ln in enumerate(lines) if end in ln) if end else len(lines)
    tree = ast.parse(text)
    return [n.name for n in tree.body if isinstance(n, ast.FunctionDef) and lo < n.lineno - 1 < hi]


def _mirrored(names: list[str], only: set[str]) -> list[str]:
    return [n for n in names if n not in only]


def test_the_ray_kernel_has_the_same_functions_in_the_same_order() -> None:
    glsl = glsl_functions("// Per-pixel kernel", "// Shading")
    numpy = numpy_functions(
        ROOT / "stimuli" / "reference.py", "# Per-pixel kernel", "# Textbook method"
    )
    assert _mirrored(glsl, GLSL_ONLY) == [n.lstrip("_") for n in _mirrored(numpy, NUMPY_ONLY)]
    assert "solve_quadratic" in glsl and "intersect_surface" in glsl  # the parse found the kernel


def test_the_shading_has_the_same_functions_in_the_same_order() -> None:
    glsl = glsl_functions("// Shading", "// Scene: the nearest hit")
    numpy = numpy_functions(ROOT / "stimuli" / "shading.py")
    assert (
        _mirrored(glsl, GLSL_ONLY)
        == _mirrored(numpy, NUMPY_ONLY)
        == [
            "pcg3d",
            "random_dot_offsets",
            "texture_albedo",
            "shade",
        ]
    )


def test_the_parse_notices_a_function_out_of_order(tmp_path: Path) -> None:
    """The check above can fail: the same parse of a shader with two functions swapped."""
    names = glsl_functions("// Per-pixel kernel", "// Shading")
    i, j = names.index("ray_origin"), names.index("solve_quadratic")
    swapped = names.copy()
    swapped[i], swapped[j] = swapped[j], swapped[i]
    numpy = numpy_functions(
        ROOT / "stimuli" / "reference.py", "# Per-pixel kernel", "# Textbook method"
    )
    assert _mirrored(swapped, GLSL_ONLY) != [n.lstrip("_") for n in _mirrored(numpy, NUMPY_ONLY)]

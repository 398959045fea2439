"""Golden images of the display path, compared on Mesa llvmpipe only.

A missing golden fails; `pytest --regen-golden` rewrites them. On a mismatch the rendered image
and a diff (differences amplified 32 times) are written to tests/golden/failures/.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from quadprobe.config import build_experiment
from quadprobe.stimuli.gl.context import headless_context
from quadprobe.stimuli.gl.renderer import GLRenderer

pytestmark = pytest.mark.gl

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden"
CASES = [
    ("demo.yaml", "egg", "fp32"),
    ("demo.yaml", "saddle", "fp32"),
    ("figure2.yaml", "ellipsoid", "fp64"),
]
#: EGL and OSMesa agree within one code value; a golden allows the same, on at most 0.1 % of pixels
MAX_CODE_DIFF = 1
MAX_DIFFERING_FRACTION = 1e-3


@pytest.fixture(scope="module")
def renderer():
    context = headless_context()
    if "llvmpipe" not in context.renderer:
        context.release()
        pytest.skip(f"golden images are for llvmpipe; this is {context.renderer}")
    yield GLRenderer(context.ctx)
    context.release()


@pytest.mark.parametrize(
    ("experiment", "scene_id", "precision"), CASES, ids=[f"{e}:{s}" for e, s, _ in CASES]
)
def test_golden_image(renderer, request, experiment: str, scene_id: str, precision: str) -> None:
    exp, _ = build_experiment(ROOT / "experiments" / experiment, resolve=False)
    frame = renderer.image(exp.scenes[scene_id], exp.camera, exp.encoding, precision=precision)
    name = f"{Path(experiment).stem}_{scene_id}.png"
    path = GOLDEN / name
    if request.config.getoption("--regen-golden"):
        Image.fromarray(frame.codes, mode="L").save(path)
        return
    assert path.is_file(), f"missing golden {path}; create it with pytest --regen-golden"
    golden = np.asarray(Image.open(path))
    assert golden.shape == frame.codes.shape
    diff = np.abs(golden.astype(int) - frame.codes.astype(int))
    bad = diff > MAX_CODE_DIFF
    if bad.mean() > MAX_DIFFERING_FRACTION or diff.max() > 8:
        failures = GOLDEN / "failures"
        failures.mkdir(exist_ok=True)
        Image.fromarray(frame.codes, mode="L").save(failures / name)
        Image.fromarray(np.clip(diff * 32, 0, 255).astype(np.uint8), mode="L").save(
            failures / f"diff-{name}"
        )
        pytest.fail(
            f"{name}: {int(bad.sum())} pixels differ by more than {MAX_CODE_DIFF} code (max {diff.max()}); "
            f"see {failures}"
        )

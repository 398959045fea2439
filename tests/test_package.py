"""quadprobe as users install it: the README's Python interface, and a wheel on its own."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def readme_section(title: str) -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, f"no Python example under '## {title}'"
    return "\n".join(blocks)


@pytest.mark.gl
def test_the_readme_python_interface_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    os.chdir(tmp_path)
    exec(compile(readme_section("Python interface"), "README.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    shape, lum, hits = out[0].rsplit(" ", 2)
    assert shape == "(1080, 1920)" and 0 < float(lum) < 1 and int(hits) > 100_000
    assert [ln.split()[0] for ln in out[1:]] == [
        "centre",
        "upper_left",
        "A",
        "B",
        "saddle_centre",
        "saddle_C",
    ]


def test_the_api_doctest() -> None:
    import doctest

    import quadprobe.api

    result = doctest.testmod(quadprobe.api)
    assert result.attempted >= 4 and result.failed == 0


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel as a build frontend makes it without isolation: setuptools' PEP 517 hook,
    called in a fresh process in the checkout (the locked environment has no pip)."""
    out = tmp_path_factory.mktemp("wheel")
    hook = "import sys, setuptools.build_meta as b; b.build_wheel(sys.argv[1])"
    subprocess.run([sys.executable, "-c", hook, str(out)], cwd=ROOT, check=True,
                   capture_output=True, timeout=600)  # fmt: skip
    (path,) = out.glob("quadprobe-*.whl")
    return path


def test_the_wheel_installs_one_top_level_package(wheel: Path) -> None:
    names = zipfile.ZipFile(wheel).namelist()
    top = {
        n.split("/", 1)[0]
        for n in names
        if not n.split("/", 1)[0].endswith((".dist-info", ".data"))
    }
    assert top == {"quadprobe"}
    for needed in ("quadprobe/stimuli/shaders/quadric.frag", "quadprobe/experiments/grid.yaml",
                   "quadprobe/data_schema/trial.schema.json", "quadprobe/config/models.py",
                   "quadprobe/stimuli/luts/manifest.json", "quadprobe/stimuli/luts/sRGB-4096.f32",
                   "quadprobe/stimuli/luts/BT.1886-4096.f32"):  # fmt: skip
        assert needed in names, needed


def test_the_wheel_works_on_its_own_from_any_folder(wheel: Path, tmp_path: Path) -> None:
    """A fresh environment with the wheel (its dependencies borrowed from this one's
    site-packages, without this checkout's editable install), run from an empty folder."""
    env_dir = tmp_path / "env"
    subprocess.run(
        [sys.executable, "-m", "venv", "--without-pip", str(env_dir)], check=True, timeout=120
    )
    python = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               check=True, capture_output=True, text=True).stdout.strip())  # fmt: skip
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)  # a wheel is installed by unpacking it (no scripts here: -m quadprobe)
    # the dependencies, as a plain path entry: .pth files there (the editable install) are not run
    (site / "dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}

    def qp(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([str(python), "-m", "quadprobe", *args], cwd=work, env=env,
                              capture_output=True, text=True, timeout=600)  # fmt: skip

    where = subprocess.run([str(python), "-c", "import quadprobe; print(quadprobe.__file__)"], cwd=work,
                           env=env, capture_output=True, text=True, check=True).stdout  # fmt: skip
    assert where.startswith(str(site)), where
    r = qp("examples", "--copy", "mine")
    assert r.returncode == 0, r.stderr
    assert {p.name for p in (work / "mine").iterdir()} >= {
        "demo.yaml",
        "grid.yaml",
        "figure2.yaml",
        "stiff.yaml",
    }
    r = qp("validate", "mine/demo.yaml")
    assert r.returncode == 0 and "valid: experiment 'demo'" in r.stdout, r.stderr
    r = qp("demo", "--out", "demo-output")
    assert r.returncode == 0, r.stderr[-2000:]
    assert (work / "demo-output" / "analysis" / "report.md").is_file()
    assert (work / "demo-output" / "data" / "sub-SIM01_ses-1_task-grid.csv").is_file()


def test_the_readme_counts_and_names_every_bundled_example() -> None:
    """It said seven examples when there were ten."""
    text = (ROOT / "README.md").read_text()
    m = re.search(r"`experiments/` holds (\w+) examples: (.*?)\n\n", text, flags=re.S)
    assert m is not None
    numbers = {"seven": 7, "eight": 8, "nine": 9, "ten": 10, "eleven": 11, "twelve": 12}
    bundled = sorted(p.name for p in (ROOT / "experiments").glob("*.yaml"))
    assert numbers[m.group(1)] == len(bundled)
    assert all(f"`{name}`" in m.group(2) for name in bundled), bundled


def test_every_preview_command_in_the_readme_names_its_output_folder() -> None:
    """`quadprobe preview experiments/contours.yaml` fails without --out."""
    text = (ROOT / "README.md").read_text()
    commands = re.findall(r"quadprobe preview [^`\n]*", text)
    assert commands
    assert all("--out" in c for c in commands), [c for c in commands if "--out" not in c]


def test_every_package_of_the_tree_is_in_the_wheel() -> None:
    """Each folder of app/ and stimuli/ with an __init__.py is a package pyproject.toml lists
    (a package left out is missing from the wheel while an editable install still finds it)."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])  # fmt: skip
    found = {"quadprobe"}
    for base, prefix in ((ROOT / "app", "quadprobe"), (ROOT / "stimuli", "quadprobe.stimuli")):
        for init in base.rglob("__init__.py"):
            parts = init.parent.relative_to(base).parts
            if (
                parts
                and "__pycache__" not in parts
                and not (base.name == "app" and parts[0] == "stimuli")
            ):
                found.add(".".join((prefix, *parts)))
    found.add("quadprobe.stimuli")
    assert found <= listed, sorted(found - listed)

"""The built wheel stands alone: installed into a fresh virtual environment outside the checkout,
its CLI, a short demo and the README's Python example run from package data only.

Slow (about 3 minutes on 2 cores: the install takes torch from this machine's disk and the other
dependencies from the package index or pip's cache); `make test-slow` and CI run it.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

pytestmark = pytest.mark.slow


def _run(command: list[str], cwd: Path, timeout: int = 900) -> subprocess.CompletedProcess:
    # No PYTHONPATH and a cwd outside the checkout: only the installed package can be imported.
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["HF_HUB_OFFLINE"] = "1"
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{' '.join(command)} exited {done.returncode}:\n{done.stdout[-3000:]}\n" \
                                 f"{done.stderr[-3000:]}"
    return done


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """(the fresh environment's bin folder, a work folder outside the checkout)."""
    base = tmp_path_factory.mktemp("install")
    wheels = base / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(wheels)], cwd=base)
    (wheel,) = wheels.glob("intergen_phys-*.whl")
    env = base / "env"
    _run([sys.executable, "-m", "venv", str(env)], cwd=base)
    _run([str(env / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)], cwd=base)
    work = base / "work"
    work.mkdir()
    return env / "bin", work


def test_the_wheel_carries_the_data_it_needs(installed):
    bin_dir, work = installed
    where = _run([str(bin_dir / "python"), "-c",
                  "import importlib.resources as r, intergen_phys, humanoid_xml;"
                  "print(intergen_phys.__file__);"
                  "print(all((r.files('intergen_phys') / 'assets' / n).is_file() for n in ('demo.pt', "
                  "'real_baseline.json')), (r.files('humanoid_xml') / 'two_person_scene.xml').is_file())"], work)
    package, found = where.stdout.splitlines()
    assert not Path(package).resolve().is_relative_to(ROOT), package  # the installed copy, not the checkout
    assert found == "True True"


def test_the_installed_cli_runs_help_and_a_short_demo(installed):
    bin_dir, work = installed
    assert "demo" in _run([str(bin_dir / "intergen-phys"), "--help"], work).stdout
    demo = _run([str(bin_dir / "intergen-phys"), "demo", "--out", "d", "--frames", "24", "--project", "end1",
                 "--no-render"], work)
    assert (work / "d" / "projected.npz").is_file() and (work / "d" / "report.md").is_file()
    assert "reaction sample skipped: no --partner given" in demo.stdout


def test_the_readme_python_example_runs_installed(installed):
    bin_dir, work = installed
    section = README.read_text().split("## Python API", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    (work / "example.py").write_text(code)
    printed = _run([str(bin_dir / "python"), "example.py"], work).stdout
    assert printed.startswith("plain ") and "\nprojected " in printed
    assert (work / "handshake.npz").is_file() and (work / "handshake_smpl_p2.npz").is_file()

"""The layering the design promises: physics and the clip format never load torch, the model never
loads MuJoCo (each checked in a fresh interpreter, since this test process has both loaded)."""

import subprocess
import sys


def _modules_after(imports: list[str]) -> set[str]:
    code = f"import sys; import {', '.join(imports)}; print('\\n'.join(sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return set(out.split())


def test_audit_path_leaves_torch_out():
    loaded = _modules_after(["intergen_phys", "intergen_phys.physics", "intergen_phys.audit",
                             "intergen_phys.physics.project", "intergen_phys.physics.track",
                             "intergen_phys.formats.convert", "intergen_phys.viz",
                             # what a projection worker process imports (its jobs, its start)
                             "intergen_phys.sampling.projection", "intergen_phys.workers"])
    assert "torch" not in loaded


def test_model_leaves_mujoco_out():
    loaded = _modules_after(["intergen_phys.model.denoiser", "intergen_phys.model.diffusion",
                             "intergen_phys.model.losses", "intergen_phys.model.checkpoint", "intergen_phys.train"])
    assert "mujoco" not in loaded


def test_curated_api_resolves_every_name():
    import intergen_phys

    for name in intergen_phys.__all__:
        assert getattr(intergen_phys, name) is not None, name
    assert intergen_phys.load_clip.__module__ == "intergen_phys.formats.clip"


def test_no_module_reaches_outside_the_package():
    """Paths beside a checkout (``../shared``, ``parents[3]``) do not exist in an installed wheel:
    data comes from package resources or from a path the user names (tests/test_install.py runs it)."""
    import re
    from pathlib import Path

    package = Path(__file__).resolve().parents[1] / "intergen_phys"
    pattern = re.compile(r"parents\[[2-9]\]|/\s*[\"']shared[\"']|Path\([\"']\.\./shared")  # path building, not prose
    offenders = [f"{path.relative_to(package)}:{n}" for path in sorted(package.rglob("*.py"))
                 for n, line in enumerate(path.read_text().splitlines(), 1)
                 if pattern.search(line) and not line.lstrip().startswith("#")]
    assert not offenders, offenders

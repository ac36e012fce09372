"""Regenerate the shipped MJCF files in humanoid_xml/ from intergen_phys.physics.scene.

The scene builder is the one source of the humanoid; these files are its output for the
reference skeleton (one person, and the two-person scene), for viewing and for tools that
want a file. tests/test_physics.py checks they are current.

    python scripts/write_humanoid_xml.py
"""

from pathlib import Path

from intergen_phys.fileio import atomic_write_text
from intergen_phys.physics.scene import build_spec

ROOT = Path(__file__).resolve().parents[1] / "humanoid_xml"


def render() -> dict[str, str]:
    return {"humanoid.xml": build_spec(persons=1, name="smpl22_capsule_humanoid").to_xml(),
            "two_person_scene.xml": build_spec(persons=2).to_xml()}


if __name__ == "__main__":
    for name, text in render().items():
        atomic_write_text(ROOT / name, text)
        print(ROOT / name)

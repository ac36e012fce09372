"""Build the CMU motion capture in ``../shared/data/cmu`` into the InterHuman layout.

What is real and what is composed (also written to ``DIR/README.md`` and ``sources.json``):

* ``real`` items: the real two-person captures (``pairs/18_01.bvh`` + ``pairs/19_01.bvh``,
  "walk, shake hands"): both persons as captured, in one world frame and timeline.
* ``composed`` items: two *independent* single-person trials placed in one scene by this
  builder. They share no interaction; the text says so ("the first person ...; the
  second person ..."). Person B is turned by a random yaw and set 1.2-2.5 m beside
  person A's start, re-drawn until the two stay >= 0.8 m apart (pelvis) and no joints come
  within 0.3 m, so composed items never interpenetrate.

Each person is converted BVH -> SMPL-22 joints at 30 fps (:mod:`intergen_phys.formats.convert`),
local 6D rotations come from inverse kinematics, and the raw files are written Z-up in the
312-column InterHuman layout, so the InterHuman reader (and the official loader) reads
them unchanged.
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from intergen_phys.errors import DatasetError, IntergenPhysError
from intergen_phys.fileio import atomic_write_text
from intergen_phys.formats.convert import bvh_to_clip
from intergen_phys.formats.interhuman import save_raw_motion
from intergen_phys.representation import joints_to_raw

MIN_PELVIS_DISTANCE_M = 0.8
MIN_JOINT_DISTANCE_M = 0.3
PLACEMENT_TRIES = 200


@dataclass(frozen=True)
class BuildResult:
    out: Path
    real: list[str]
    composed: list[str]
    bad: list[tuple[str, str]]


def read_index(path: Path) -> dict[str, str]:
    """Trial id -> description from ``cmu-mocap-index.csv`` (latin-1, header lines skipped)."""
    out: dict[str, str] = {}
    try:
        with path.open(encoding="latin-1", newline="") as handle:
            for row in csv.reader(handle):
                if len(row) >= 2 and re.fullmatch(r"\d+_\d+", row[0].strip()):
                    out[row[0].strip()] = row[1].strip()
    except OSError as err:
        raise DatasetError(f"cannot read the CMU index: {err}", path) from None
    return out


def clean_description(text: str) -> str:
    """Drop CMU's "(2 subjects - subject A)" notes and stray whitespace."""
    return re.sub(r"\s*\(2 subjects - subject [AB]\)", "", text).strip().rstrip(",")


def _yaw_matrix(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def place_pair(a: np.ndarray, b: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Person ``b`` (T, 22, 3) moved into ``a``'s scene without ever touching ``a``."""
    across = a[0, 2] - a[0, 1]
    lateral = np.array([across[0], 0.0, across[2]])
    lateral /= np.linalg.norm(lateral)
    best, best_gap = None, -np.inf
    for _ in range(PLACEMENT_TRIES):
        turned = (b - b[0, 0] * [1, 0, 1]) @ _yaw_matrix(rng.uniform(-np.pi, np.pi)).T
        side = rng.choice([-1.0, 1.0]) * rng.uniform(1.2, 2.5)
        moved = turned + (a[0, 0] * [1, 0, 1] + side * lateral)
        pelvis_gap = np.linalg.norm((a[:, 0] - moved[:, 0])[:, [0, 2]], axis=-1).min()
        joint_gap = np.linalg.norm(a[:, :, None] - moved[:, None], axis=-1).min()
        gap = min(pelvis_gap - MIN_PELVIS_DISTANCE_M, joint_gap - MIN_JOINT_DISTANCE_M)
        if gap > best_gap:
            best, best_gap = moved, gap
        if gap >= 0:
            break
    if best_gap < 0:
        raise DatasetError("could not place the two trials apart")
    return best


def build_cmu(
    cmu_dir: str | Path, out_dir: str | Path, partners_per_trial: int = 2, val_fraction: float = 0.1, seed: int = 0
) -> BuildResult:
    """Write the CMU data as an InterHuman folder; returns what was written and skipped."""
    cmu_dir, out = Path(cmu_dir), Path(out_dir)
    index = read_index(cmu_dir / "cmu-mocap-index.csv")
    rng = np.random.default_rng(seed)
    sources: dict[str, dict] = {}
    bad: list[tuple[str, str]] = []
    real: list[str] = []

    def write_item(item_id: str, j1: np.ndarray, j2: np.ndarray, texts: list[str], info: dict) -> None:
        save_raw_motion(out / "motions_processed" / "person1" / f"{item_id}.npy", joints_to_raw(j1))
        save_raw_motion(out / "motions_processed" / "person2" / f"{item_id}.npy", joints_to_raw(j2))
        atomic_write_text(out / "annots" / f"{item_id}.txt", "\n".join(texts) + "\n")
        sources[item_id] = info

    pair_rows = []
    tsv = cmu_dir / "two_person_trials.tsv"
    if tsv.is_file():
        with tsv.open(encoding="utf-8") as handle:
            pair_rows = [r for r in csv.DictReader(handle, delimiter="\t")]
    for row in pair_rows:
        fa, fb = cmu_dir / "pairs" / f"{row['file_A']}.bvh", cmu_dir / "pairs" / f"{row['file_B']}.bvh"
        if not (fa.is_file() and fb.is_file()):
            continue
        try:
            clip = bvh_to_clip([fa, fb])
        except IntergenPhysError as err:
            bad.append((f"{row['file_A']}+{row['file_B']}", str(err)))
            continue
        desc = clean_description(row["description_A"])
        item_id = f"real_{row['file_A']}_{row['file_B']}"
        texts = [f"two people {desc}", f"two people: {desc}", desc]
        write_item(item_id, clip.joints[0], clip.joints[1], texts,
                   {"kind": "real", "files": [fa.name, fb.name], "text_source": "cmu-mocap-index.csv"})
        real.append(item_id)

    singles: dict[str, np.ndarray] = {}
    for path in tqdm(sorted((cmu_dir / "single").glob("*.bvh")), desc="single trials", leave=False):
        try:
            singles[path.stem] = bvh_to_clip([path]).joints[0]
        except IntergenPhysError as err:
            bad.append((path.stem, str(err)))
    names = sorted(singles)
    composed: list[str] = []
    for name in tqdm(names, desc="composed pairs", leave=False):
        others = [n for n in names if n != name]
        for partner in rng.choice(others, size=min(partners_per_trial, len(others)), replace=False):
            frames = min(singles[name].shape[0], singles[partner].shape[0])
            a, b = singles[name][:frames], singles[partner][:frames]
            try:
                b = place_pair(a, b, rng)
            except DatasetError as err:
                bad.append((f"{name}+{partner}", err.message))
                continue
            da, db = clean_description(index.get(name, "move")), clean_description(index.get(partner, "move"))
            texts = [f"the first person: {da}; the second person: {db}",
                     f"one person does this: {da}, while another person nearby does this: {db}"]
            item_id = f"composed_{name}_{partner}"
            write_item(item_id, a, b, texts, {"kind": "composed", "files": [f"{name}.bvh", f"{partner}.bvh"],
                                              "text_source": "cmu-mocap-index.csv"})
            composed.append(item_id)
    if not real and not composed:
        raise DatasetError("no CMU trials could be built", cmu_dir)

    order = rng.permutation(len(composed))
    n_val = max(1, int(round(val_fraction * len(composed)))) if composed else 0
    val = sorted(composed[k] for k in order[:n_val])
    train = sorted(set(composed) - set(val)) + real
    splits = {"train": train, "val": val, "test": real}
    for split, ids in splits.items():
        atomic_write_text(out / "split" / f"{split}.txt", "".join(f"{i}\n" for i in ids))
    atomic_write_text(out / "ignore_list.txt", "")
    atomic_write_text(out / "sources.json", json.dumps(sources, indent=1, sort_keys=True) + "\n")
    atomic_write_text(out / "README.md", _readme(real, composed, splits, bad, seed, partners_per_trial))
    return BuildResult(out, real, composed, bad)


def _readme(real, composed, splits, bad, seed, partners) -> str:
    lines = [
        "# CMU motion capture in the InterHuman layout",
        "",
        "Built by `intergen-phys data build-cmu` from the CMU Graphics Lab Motion Capture Database",
        "(mocap.cs.cmu.edu; created with funding from NSF EIA-0196217).",
        "",
        f"* **real two-person captures: {len(real)}** ({', '.join(real) or 'none'}): both persons as captured,",
        "  one world frame and timeline.",
        f"* **composed pairs: {len(composed)}**: two independent single-person trials placed in one scene",
        f"  by the builder ({partners} random partners per trial, seed {seed}); no real interaction. Person B",
        f"  is turned by a random yaw and set 1.2-2.5 m beside A, kept >= {MIN_PELVIS_DISTANCE_M} m apart (pelvis)",
        f"  and >= {MIN_JOINT_DISTANCE_M} m (any joints). Their ids start with `composed_`.",
        "",
        "Splits: " + ", ".join(f"{k} {len(v)}" for k, v in splits.items()) + ". The test split is the real",
        "capture, which is also in train (it is the only real one): not a held-out evaluation.",
        "",
        "Per item: `motions_processed/person{1,2}/ID.npy` (T, 312) float32, Z-up, 30 fps (columns 0:66 the",
        "22 SMPL joint positions, 186:312 the 21 x 6D local rotations from inverse kinematics, the rest zero),",
        "`annots/ID.txt` (texts from `cmu-mocap-index.csv`). `sources.json` lists each item's source files.",
    ]
    if bad:
        lines += ["", "Skipped:"] + [f"* {name}: {why}" for name, why in bad]
    return "\n".join(lines) + "\n"

"""A reader of the InterHuman dataset layout, usable for the real data and the CMU build.

Layout::

    ROOT/annots/N.txt                       one description per line
    ROOT/motions_processed/person1/N.npy    raw motion, Z-up, 30 fps (see formats.interhuman)
    ROOT/motions_processed/person2/N.npy
    ROOT/split/{train,val,test}.txt         ids, one per line (ROOT/{train,...}.txt also read)
    ROOT/ignore_list.txt                    ids to skip (optional)

Each item is what the official dataset yields, made reproducible: a random window of at
most ``max_length`` frames, an optional left/right mirror (``mirror=True`` doubles the
training set with ``_swap`` items, texts swapped), a random person order before processing,
official processing and alignment, zero padding with a frame mask, and a second random
person order after padding. Randomness comes from ``seed``, the epoch and the index.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from intergen_phys.data.text_labels import swap_left_right_words
from intergen_phys.data.windows import crop_window, pad_to_length
from intergen_phys.errors import DatasetError, IntergenPhysError
from intergen_phys.formats.interhuman import load_annotation, load_raw_motion
from intergen_phys.motion.processing import process_pair
from intergen_phys.motion.representation import mirror

SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class Record:
    name: str
    person1: Path
    person2: Path
    texts: tuple[str, ...]
    mirrored: bool


def read_split(root: Path, split: str) -> list[str]:
    """Ids of ``split`` from ``ROOT/split/<split>.txt`` (or ``ROOT/<split>.txt``)."""
    if split not in SPLITS:
        raise DatasetError(f"unknown split {split!r}; one of {SPLITS}", root)
    for candidate in (root / "split" / f"{split}.txt", root / f"{split}.txt"):
        if candidate.is_file():
            return [ln.strip() for ln in candidate.read_text(encoding="utf-8").splitlines() if ln.strip()]
    raise DatasetError(f"no split file split/{split}.txt", root)


class InterHumanDataset:
    """Indexable dataset of training samples; ``dataset[i]`` returns a dict of arrays.

    Keys: ``motion`` (max_length, 2, 262) float32 metres, ``mask`` (max_length,),
    ``length`` int, ``text`` str, ``name`` str. ``bad_items`` lists ids skipped at
    indexing with the reason (unreadable or missing files, empty annotations).
    """

    def __init__(
        self,
        root: str | Path,
        split: str = "train",
        max_length: int = 300,
        min_length: int = 15,
        mirror_augment: bool | None = None,
        swap_persons: bool = True,
        official_text_swap: bool = False,
        seed: int = 0,
    ) -> None:
        self.root = Path(root)
        if not self.root.exists():
            raise DatasetError("no such folder", self.root)
        if not self.root.is_dir():
            raise DatasetError("is a file, not an InterHuman folder", self.root)
        if not (self.root / "motions_processed" / "person1").is_dir():
            raise DatasetError("not an InterHuman folder: no motions_processed/person1/", self.root)
        self.max_length, self.min_length = max_length, min_length
        self.swap_persons = swap_persons
        self.seed = seed
        self.epoch = 0
        mirror_augment = split == "train" if mirror_augment is None else mirror_augment
        ignore_path = self.root / "ignore_list.txt"
        ignored = set(ignore_path.read_text(encoding="utf-8").split()) if ignore_path.is_file() else set()
        self.records: list[Record] = []
        self.bad_items: list[tuple[str, str]] = []
        for name in read_split(self.root, split):
            if name in ignored:
                continue
            p1 = self.root / "motions_processed" / "person1" / f"{name}.npy"
            p2 = self.root / "motions_processed" / "person2" / f"{name}.npy"
            try:
                texts = tuple(load_annotation(self.root / "annots" / f"{name}.txt"))
                frames = load_raw_motion(p1).shape[0]
                if load_raw_motion(p2).shape[0] != frames:
                    raise DatasetError("person1 and person2 differ in length", p2)
            except IntergenPhysError as err:
                self.bad_items.append((name, str(err)))
                continue
            if frames - 1 < min_length:
                self.bad_items.append((name, f"{frames} frames, fewer than min_length+1 = {min_length + 1}"))
                continue
            self.records.append(Record(name, p1, p2, texts, False))
            if mirror_augment:
                swapped = tuple(swap_left_right_words(t, official_text_swap) for t in texts)
                self.records.append(Record(f"{name}_swap", p1, p2, swapped, True))
        if not self.records:
            raise DatasetError(f"split {split!r} has no usable items", self.root)

    def __len__(self) -> int:
        return len(self.records)

    def set_epoch(self, epoch: int) -> None:
        """Change the random stream (windows, person order, text choice) per epoch."""
        self.epoch = epoch

    def __getitem__(self, index: int) -> dict:
        record = self.records[index]
        rng = np.random.default_rng([self.seed, self.epoch, index])
        raw1, raw2 = load_raw_motion(record.person1), load_raw_motion(record.person2)
        if record.mirrored:
            raw1, raw2 = mirror(raw1), mirror(raw2)
        # +1 raw frame: processing drops the last frame.
        start, stop = crop_window(raw1.shape[0], self.max_length + 1, rng)
        raw1, raw2 = raw1[start:stop], raw2[start:stop]
        if self.swap_persons and rng.random() > 0.5:
            raw1, raw2 = raw2, raw1
        features, _ = process_pair(raw1, raw2)
        motion, mask = pad_to_length(features.transpose(1, 0, 2), self.max_length)
        if self.swap_persons and rng.random() > 0.5:
            motion = motion[:, ::-1].copy()
        text = record.texts[int(rng.integers(len(record.texts)))]
        return {"motion": motion, "mask": mask, "length": int(mask.sum()), "text": text, "name": record.name}

"""What an audit reads: clips, folders, BVH pairs, InterHuman pairs, as named items; shards of them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from intergen_phys.errors import ParameterError
from intergen_phys.formats.clip import Clip


@dataclass(frozen=True)
class Item:
    """One thing to audit: a display name and the paths (+ kind) to load it from."""

    name: str
    kind: str  # "clip", "bvh", "interhuman"
    paths: tuple[str, ...]

    def load(self) -> Clip:
        from intergen_phys.formats.clip import load_clip
        from intergen_phys.formats.convert import bvh_to_clip, interhuman_to_clip

        if self.kind == "clip":
            return load_clip(self.paths[0])
        if self.kind == "bvh":
            return bvh_to_clip(list(self.paths))
        return interhuman_to_clip(self.paths[0])


def file_stem(name: str) -> str:
    """An item's name as one file name beside the report (plots, page payloads): a folder-relative
    name's ``/`` becomes ``__``."""
    return name.replace("/", "__")


def collect_items(paths: Sequence[str | Path]) -> tuple[list[Item], dict[str, str]]:
    """Items to audit and the inputs that cannot be one (name -> reason)."""
    items: list[Item] = []
    bad: dict[str, str] = {}
    pending_bvh: list[Path] = []

    def flush_bvh() -> None:
        while pending_bvh:
            pair = tuple(str(p) for p in pending_bvh[:2])
            del pending_bvh[:2]
            items.append(Item("+".join(Path(p).stem for p in pair), "bvh", pair))

    for raw in paths:
        path = Path(raw)
        if path.suffix.lower() == ".bvh":
            pending_bvh.append(path)
            continue
        flush_bvh()
        if path.is_dir():
            person1 = path / "motions_processed" / "person1"
            if person1.is_dir():
                items += [Item(p.stem, "interhuman", (str(p),)) for p in sorted(person1.glob("*.npy"))]
            else:
                found = sorted(path.rglob("*.npz"))
                items += [Item(str(p.relative_to(path).with_suffix("")), "clip", (str(p),)) for p in found]
                motions = folder_bvh_items(path)
                items += motions
                if not found and not motions:
                    bad[str(path)] = "folder holds no clips (.npz) or BVH files and is not an InterHuman folder"
        elif path.suffix.lower() == ".npy":
            items.append(Item(path.stem, "interhuman", (str(path),)))
        elif path.exists() or path.suffix.lower() == ".npz":
            items.append(Item(path.stem, "clip", (str(path),)))
        else:
            bad[str(path)] = "no such file or folder"
    flush_bvh()
    return items, bad


def folder_bvh_items(folder: Path) -> list[Item]:
    """The BVH files under ``folder`` as items: ``NAME_p1.bvh`` with ``NAME_p2.bvh`` as one two-person
    item (the naming ``convert`` writes), every other BVH file as a one-person item."""
    import re

    files = sorted(folder.rglob("*.bvh"))
    pattern = re.compile(r"^(.*)_p([12])$")
    pairs: dict[Path, dict[str, Path]] = {}
    for f in files:
        match = pattern.match(f.stem)
        if match:
            pairs.setdefault(f.with_name(match.group(1)), {})[match.group(2)] = f
    paired = {f for group in pairs.values() if len(group) == 2 for f in group.values()}
    items = [Item(str(base.relative_to(folder)), "bvh", (str(group["1"]), str(group["2"])))
             for base, group in sorted(pairs.items()) if len(group) == 2]
    items += [Item(str(f.relative_to(folder).with_suffix("")), "bvh", (str(f),)) for f in files if f not in paired]
    return items


def parse_shard(text: str | None) -> tuple[int, int] | None:
    """``"K/N"`` (1 <= K <= N) -> ``(K, N)``."""
    if text is None:
        return None
    try:
        k, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise ParameterError("shard", f"must look like K/N (e.g. 2/8), got {text!r}") from None
    if not 1 <= k <= n:
        raise ParameterError("shard", f"{text}: need 1 <= K <= N")
    return k, n


def shard_items(items: list[Item], shard: tuple[int, int] | None) -> list[Item]:
    if shard is None:
        return items
    k, n = shard
    return [it for i, it in enumerate(sorted(items, key=lambda it: it.name)) if i % n == k - 1]


def unique_names(items: list[Item]) -> list[Item]:
    seen: dict[str, int] = {}
    out = []
    for it in items:
        count = seen.get(it.name, 0)
        seen[it.name] = count + 1
        out.append(it if count == 0 else Item(f"{it.name}#{count + 1}", it.kind, it.paths))
    return out

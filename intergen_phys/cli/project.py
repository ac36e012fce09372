"""``intergen-phys project``: the physics projection applied to finished clips (another model's
outputs, converted captures), each written with its diagnostics in ``meta["projection"]``."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from intergen_phys.cli.common import (
    EXIT_OK,
    EXIT_PARTIAL,
    add_force_option,
    check_output_folder,
    load_clip_arg,
    refuse_existing,
    report_bad_items,
    wrote,
)
from intergen_phys.errors import IntergenPhysError

DEFAULT_STRENGTH = "rigid"


def register(sub) -> None:
    from intergen_phys.physics.project import STRENGTHS

    p = sub.add_parser("project", help="project finished clips toward physical plausibility (rigid bones, planted "
                                       "feet, no penetration)")
    p.add_argument("inputs", nargs="+", metavar="CLIP_OR_DIR",
                   help="clips (.npz), folders of clips or BVH files, BVH pairs, InterHuman files (as audit "
                        "reads them)")
    p.add_argument("--out", required=True, help="folder for the projected clips (NAME.npz, as the inputs are named)")
    p.add_argument("--strength", choices=STRENGTHS, default=DEFAULT_STRENGTH,
                   help="rigid (default: one constrained solve per frame on the rigid humanoids), kinematic "
                        "or simulation (the earlier passes, kept as baselines)")
    p.add_argument("--hold", type=int, choices=[1, 2], help="keep this person exactly as it is (a captured partner)")
    p.add_argument("--rest", metavar="CLIP",
                   help="a clip of the same persons whose median bone lengths size the rigid bodies (default: "
                        "each input's own medians; rigid strength only)")
    p.add_argument("--settle", action="store_true",
                   help="solve again where the audit sees a foot slide under a standing person, held where "
                        "the person's planted toes are (as the sampling finish does: a generated clip's toe held "
                        "a few cm up or shaking; rigid strength only)")
    p.add_argument("--run-steps", action="store_true",
                   help="where a person runs, hold its low toes on the floor and step them in a run's rhythm "
                        "(as the sampling finish does: a generated runner's feet glide; rigid strength only). For "
                        "generated clips: a real runner steps already, and the rule moves it (7 CMU runs: 5-8 cm, "
                        "teleport flags on 5)")
    p.add_argument("--no-labels", action="store_true",
                   help="ignore the clips' foot-contact labels (features); plant feet from geometry alone")
    p.add_argument("--workers", type=int, default=1,
                   help="parallel processes (default 1; at most the cores this process may use), one thread each")
    add_force_option(p)
    p.set_defaults(func=run)


def _rest_lengths(path: str | None, strength: str) -> np.ndarray | None:
    if path is None:
        return None
    if strength != "rigid":
        raise IntergenPhysError("--rest: only the rigid strength keeps a given skeleton")
    from intergen_phys.physics.scene import clip_bone_lengths

    return clip_bone_lengths(load_clip_arg(path).joints.astype(np.float64))


def _contacts(clip, use_labels: bool) -> np.ndarray | None:
    """The clip's foot contact labels ``(P, T, 2)``, when it has features and they are wanted."""
    if not use_labels or clip.features is None:
        return None
    from intergen_phys.physics.metrics import foot_contact_labels

    return foot_contact_labels(clip.features)


def _project_item(job: tuple) -> tuple[str, dict | None, str | None]:
    """One input projected (in this process or a worker's): ``(name, projected, reason)``, the
    projected clip's fields or the reason it is a bad item. A job of its own, so that the
    clips of a folder can be projected side by side."""
    from intergen_phys.physics.project import ProjectionParams, project
    from intergen_phys.physics.rigid import RUN_STEPPING, RigidParams

    item, strength, hold, rest, use_labels, settle, run_steps = job
    try:
        clip = item.load()
        persons = clip.joints.shape[0]
        if hold and hold > persons:
            raise IntergenPhysError(f"--hold {hold}: the clip has {persons} person(s)")
        if rest is not None and rest.shape[0] != persons:
            raise IntergenPhysError(f"--rest holds {rest.shape[0]} person(s), the clip {persons}")
        movable = tuple(p + 1 != hold for p in range(persons))
        if not any(movable):
            raise IntergenPhysError("--hold leaves nobody to move in a one-person clip")
        params = ProjectionParams(strength=strength, rigid=RigidParams(
            settle_sliding_stances=settle, run_stepping=RUN_STEPPING if run_steps else None))
        result = project(clip.joints.astype(np.float64), clip.fps, params,
                         contacts=_contacts(clip, use_labels), movable=movable, rest_lengths=rest)
    except IntergenPhysError as err:
        return item.name, None, str(err)
    meta = {**clip.meta, "projection": {"strength": strength, "source": list(item.paths),
                                        **({"held_person": hold} if hold else {}),
                                        **({"settle_sliding_stances": True} if settle else {}),
                                        **({"run_steps": True} if run_steps else {}), **result.diagnostics}}
    return item.name, {"joints": result.joints.astype(np.float32), "fps": clip.fps, "text": clip.text,
                       "meta": meta}, None


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from intergen_phys.audit import backends
    from intergen_phys.audit.items import collect_items, unique_names
    from intergen_phys.formats.clip import Clip
    from intergen_phys.threads import at_most_usable_cores

    if args.workers < 1:
        raise IntergenPhysError(f"--workers must be >= 1, got {args.workers}")
    if args.settle and args.strength != "rigid":
        raise IntergenPhysError(f"--settle: only the rigid strength settles stances, not --strength {args.strength}")
    if args.run_steps and args.strength != "rigid":
        raise IntergenPhysError(f"--run-steps: only the rigid strength steps runners, not --strength {args.strength}")
    workers = at_most_usable_cores(args.workers, "--workers")
    out = check_output_folder(args.out)
    items, bad = collect_items(args.inputs)
    items = unique_names(items)
    if not items:
        reasons = "; ".join(f"{k}: {v}" for k, v in bad.items()) or "no inputs"
        raise IntergenPhysError(f"nothing to project ({reasons})")
    targets = {item.name: out / f"{item.name}.npz" for item in items}
    refuse_existing(targets.values(), args.force)
    rest = _rest_lengths(args.rest, args.strength)
    jobs = [(item, args.strength, args.hold, rest, not args.no_labels, args.settle, args.run_steps) for item in items]
    done = 0
    if workers > 1 and len(jobs) > 1:  # each clip whole in one worker, written here as it finishes
        results = backends.pool_results(_project_item, jobs, workers, lambda job: job[0].name)
    else:
        results = backends.serial_results(_project_item, jobs)
    for name, fields, reason in tqdm(results, total=len(jobs), desc="projecting", unit="clip"):
        if fields is None:
            bad[name] = reason
            continue
        # The features were the model's encoding of the old joints: they no longer match.
        projected = Clip(**fields)
        targets[name].parent.mkdir(parents=True, exist_ok=True)
        d = fields["meta"]["projection"]
        wrote(projected.save(targets[name]),
              f"penetration {d['penetration_before_m'] * 100:.1f} -> {d['penetration_after_m'] * 100:.1f} cm, "
              f"ground {d['ground_before_mm']:.1f} -> {d['ground_after_mm']:.1f} mm, skate {d['skate_before_mm']:.1f} "
              f"-> {d['skate_after_mm']:.1f} mm, bone-length std {d['bone_length_std_max_mm']:.2g} mm")
        done += 1
    report_bad_items(bad, done, args.inputs, "projected")
    if bad:
        print(f"projected {done} of {done + len(bad)} item(s); {len(bad)} bad", file=sys.stderr)
        return EXIT_PARTIAL
    return EXIT_OK


__all__ = ["DEFAULT_STRENGTH", "register", "run"]

"""What the subcommands share: exit codes, option groups, and argument helpers."""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from intergen_phys.errors import IntergenPhysError, ParameterError

EXIT_OK, EXIT_PARTIAL, EXIT_BAD_INPUT, EXIT_GATE, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

#: Files this command has finished writing (what a Ctrl-C keeps); see :func:`wrote`.
written: list[Path] = []


#: Library parameters whose flag is not ``--`` + the name with dashes.
#: Python parameter names (as the library's errors name them) -> the command line's flags.
FLAGS = {"schedule": "--project", "warmup_steps": "--warmup", "kind": "--from", "smooth_sigma": "--smooth",
         "alpha": "--gate-alpha", "tolerance": "--gate-tolerance", "loss_weights": "--loss-weight",
         "held": "--given", "keyframes.frames": "--at"}


def error_line(err: IntergenPhysError) -> str:
    """The one line the command line prints: a parameter shown as its flag."""
    if isinstance(err, ParameterError):
        flag = FLAGS.get(err.parameter, "--" + err.parameter.replace("_", "-"))
        text = f"{flag} {err.problem}"
        return f"{err.source}: {text}" if err.source else text
    return str(err)


def report_bad_items(bad: dict[str, str], done: int, inputs: Sequence[str], verb: str) -> None:
    """One line per bad item of a batch (stderr). Nothing ``verb`` at all is bad input: a single
    unreadable item names its own reason, more name the inputs."""
    if not done and len(bad) == 1:
        name, reason = next(iter(bad.items()))
        raise IntergenPhysError(f"nothing could be {verb}: {reason}", None if reason.startswith(name) else name)
    for name, reason in bad.items():
        print(f"bad item {name}: {reason}", file=sys.stderr)
    if not done:
        raise IntergenPhysError(f"nothing could be {verb} in {', '.join(inputs)}")


def wrote(path: str | Path, note: str = "") -> Path:
    """Record and print a finished output file."""
    path = Path(path)
    written.append(path)
    print(f"wrote {path}" + (f" ({note})" if note else ""))
    return path


def positive(name: str, value: float | None, strict: bool = True, minimum: float | None = None) -> None:
    """A numeric option must be positive (``strict``) or non-negative, and at least ``minimum``."""
    if value is None:
        return
    if not np.isfinite(value) or (value <= 0 if strict else value < 0) or (minimum is not None and value < minimum):
        need = f">= {minimum}" if minimum is not None else ("> 0" if strict else ">= 0")
        raise IntergenPhysError(f"--{name} must be {need}, got {value}")


def add_projection_options(p: argparse.ArgumentParser, default_schedule: str) -> None:
    """``--project``, ``--strength`` and ``--finish`` (the default schedule ``endK`` shortens to the
    steps there are)."""
    from intergen_phys.physics.project import STRENGTHS
    from intergen_phys.sampling.projection import DEFAULT_FINISH, FINISHES

    p.add_argument("--project", default=None,
                   help="physics projection schedule: none (the model's plain output), endK (e.g. end4), everyN, "
                        f"steps:A,B (default {default_schedule})")
    p.add_argument("--strength", choices=STRENGTHS, default=None,
                   help="projection strength: kinematic (default, fast), simulation (PD-tracking humanoids "
                        "in MuJoCo physics, slower) or rigid (one constrained solve per frame on the rigid "
                        "humanoids: bones keep their lengths, planted feet stay); needs a projection schedule")
    p.add_argument("--finish", choices=FINISHES, default=None,
                   help=f"what the last projected step ends with: rigid (the rigid solve after the step's "
                        f"strength: one set of bone lengths per person) or none (default {DEFAULT_FINISH})")
    p.set_defaults(default_schedule=default_schedule)


def schedule_of(args: argparse.Namespace) -> str:
    """``--project``, or the default (``endK`` with K at most the number of DDIM steps)."""
    if args.project is not None:
        return args.project
    steps = getattr(args, "steps", 50)
    default = args.default_schedule
    if default.startswith("end") and default[3:].isdigit():
        return f"end{min(int(default[3:]), steps)}"
    return default


def projection_from_args(args: argparse.Namespace, schedule: str | None = None):
    """The projection ``--project``/``--strength``/``--finish`` ask for (``None`` for ``none``)."""
    from intergen_phys.physics.project import ProjectionParams
    from intergen_phys.sampling.projection import DEFAULT_FINISH, Projection, parse_schedule

    schedule = schedule_of(args) if schedule is None else schedule
    parse_schedule(schedule, getattr(args, "steps", 50))  # a bad schedule fails before anything loads
    if schedule.strip().lower() == "none":
        for flag in ("strength", "finish"):
            if getattr(args, flag):
                raise IntergenPhysError(f"--{flag} needs a projection: give --project (e.g. end4), not none")
        return None
    return Projection(schedule, ProjectionParams(strength=args.strength or "kinematic"),
                      finish=args.finish or DEFAULT_FINISH)


def normalizer_from_args(args: argparse.Namespace):
    """The official normaliser from ``--mean``/``--std`` (``None`` without them)."""
    if bool(args.mean) != bool(args.std):
        raise IntergenPhysError("--mean and --std go together")
    if not args.mean:
        return None
    from intergen_phys.motion.normalizer import Normalizer

    return Normalizer.load_official(args.mean, args.std)


def load_clip_arg(path: str):
    """A clip, or any single input the converters read."""
    from intergen_phys.formats.convert import load_input

    return load_input([path])


def slug(text: str, limit: int = 40) -> str:
    """A file-name-safe short form of a prompt."""
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")[:limit] or "prompt"


def _writable_ancestor(path: Path) -> Path:
    """The nearest existing folder at or above ``path``."""
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path.cwd()


def _can_write_in(folder: Path) -> bool:
    """Whether a file can be created in ``folder``: tried, because permission bits do not tell
    (root ignores them, read-only mounts and full disks ignore them)."""
    import tempfile

    if not folder.is_dir():
        return False
    try:
        with tempfile.TemporaryFile(dir=folder, prefix=".intergen-phys-probe-"):
            return True
    except OSError:
        return False


def check_output_folder(path: str | Path, option: str = "--out") -> Path:
    """An output folder that can be written: not an existing file, inside a writable folder
    (checked before any slow work, so a wrong path fails at once)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise IntergenPhysError(f"{option} must be a folder, but this is a file", path)
    ancestor = _writable_ancestor(path)
    if not _can_write_in(ancestor):
        raise IntergenPhysError(f"{option}: cannot write inside {ancestor}", path)
    return path


def check_output_file(path: str | Path, suffixes: tuple[str, ...], option: str = "--out") -> Path:
    """An output file with one of ``suffixes`` that can be written (not a folder, its folder writable)."""
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise IntergenPhysError(f"{option} must end in {' or '.join(suffixes)}", path)
    if path.is_dir():
        raise IntergenPhysError(f"{option} is a folder, not a {'/'.join(suffixes)} file", path)
    ancestor = _writable_ancestor(path.parent)
    if not _can_write_in(ancestor):
        raise IntergenPhysError(f"{option}: cannot write inside {ancestor}", path)
    return path


FORCE_HELP = "overwrite outputs that already exist (without it an existing output is refused, nothing written)"


def add_force_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true", help=FORCE_HELP)


def refuse_existing(paths, force: bool, option: str = "--out") -> None:
    """Refuse to overwrite: the outputs in ``paths`` that exist already, unless ``--force``."""
    existing = [Path(p) for p in paths if Path(p).exists()]
    if existing and not force:
        if len(existing) == 1:
            raise IntergenPhysError(f"{option}: {existing[0]} already exists; pass --force to overwrite it or "
                                    f"choose another {option}")
        more = f" and {len(existing) - 3} more" if len(existing) > 3 else ""
        shown = ", ".join(p.name for p in existing[:3]) + more
        raise IntergenPhysError(f"{option}: {shown} already exist; pass --force to overwrite them or choose another "
                                f"{option}", existing[0].parent)


def check_run_folder(args: argparse.Namespace) -> None:
    """A training run's folder and numbers (``train``, ``train-evaluator``), before anything loads:
    the folder writable, ``--lr`` > 0, ``--warmup`` >= 0, ``--stop-after`` >= 1, and no run already
    there unless ``--resume``."""
    from intergen_phys.train import TrainError

    check_output_folder(args.out)
    positive("lr", args.lr)
    positive("warmup", args.warmup, strict=False)
    positive("stop-after", args.stop_after, minimum=1)
    if (Path(args.out) / "last.pt").exists() and not args.resume:
        raise TrainError("a run already exists here; pass --resume to continue it or choose a new --out", args.out)

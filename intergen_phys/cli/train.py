"""``intergen-phys train`` (and ``torchrun -m intergen_phys train`` for data parallel)."""

from __future__ import annotations

import argparse
from pathlib import Path

from intergen_phys.cli.common import EXIT_OK, check_run_folder, wrote

#: The defaults of a new run. The parser's defaults are None so that a resumed run can tell an option
#: given on the command line (checked against the run) from one left out (taken from the run).
DEFAULTS = {"config": "small", "text_encoder": "minilm", "steps": 1000, "batch_size": 16, "lr": 1e-4,
            "warmup": 100, "max_length": 120, "save_every": 200, "seed": 0, "loss_mode": "fixed"}
#: CLI option -> TrainOptions field, where the names differ.
FIELD = {"warmup": "warmup_steps", "loss_weight": "loss_weights", "text_dim": "overrides"}
#: Options a resumed run may change: more steps extend it, checkpoints may come more or less often.
MAY_CHANGE = {"steps", "save_every"}


def register(sub) -> None:
    p = sub.add_parser("train", help="train the denoiser on an InterHuman-layout folder (torchrun for DDP)")
    p.add_argument("--data", help="InterHuman layout folder (e.g. from `data build-cmu`); required for a new run")
    p.add_argument("--out", help="run folder: last.pt, model.pt, log.jsonl; required for a new run")
    p.add_argument("--config", help="preset: paper, small, tiny (default small)")
    p.add_argument("--text-encoder", choices=["minilm", "tiny"], help="default minilm")
    p.add_argument("--text-dim", type=int, help="override the preset's text width (tiny encoder)")
    p.add_argument("--steps", type=int, help="total steps (default 1000; on --resume, more extend the run)")
    p.add_argument("--batch-size", type=int, help="global batch, split across processes (default 16)")
    p.add_argument("--lr", type=float, help="peak learning rate (default 1e-4)")
    p.add_argument("--warmup", type=int, help="linear warm-up steps (default 100)")
    p.add_argument("--max-length", type=int, help="window length in frames (default 120)")
    p.add_argument("--save-every", type=int, help="checkpoint every N steps (default 200)")
    p.add_argument("--seed", type=int, help="default 0")
    p.add_argument("--loss-mode", choices=["fixed", "official"], help="default fixed")
    p.add_argument("--loss-weight", action="append", metavar="TERM=W",
                   help="override a loss weight (official: VEL=30, BL=10, FC=30, DM=3, JA=3, RO=0.01); repeatable")
    p.add_argument("--init-from", help="start from this checkpoint's weights and normaliser (fine-tuning)")
    p.add_argument("--resume", nargs="?", const=True, metavar="RUN",
                   help="continue the run in RUN (or in --out) from its last.pt, with the options it was "
                        "started with; an option given again must match the run's (--steps and --save-every "
                        "may change: more steps extend the run)")
    p.add_argument("--stop-after", type=int, help="stop (with a checkpoint) after this many steps in total")
    p.set_defaults(func=train)


def _given(args: argparse.Namespace) -> dict:
    """The TrainOptions fields the command line sets explicitly (options left out are absent)."""
    from intergen_phys.train import TrainError

    given = {}
    for option in ("data", "config", "text_encoder", "steps", "batch_size", "lr", "warmup", "max_length",
                   "save_every", "seed", "loss_mode", "init_from"):
        value = getattr(args, option)
        if value is not None:
            given[FIELD.get(option, option)] = value
    if args.loss_weight is not None:
        weights = {}
        for text in args.loss_weight:
            name, _, value = text.partition("=")
            try:
                weights[name.strip()] = float(value)
            except ValueError:  # no "=" leaves value empty, which float() refuses too
                raise TrainError(f"--loss-weight takes TERM=WEIGHT (e.g. BL=100), got {text!r}") from None
        given["loss_weights"] = weights
    if args.text_dim is not None or args.text_encoder == "tiny":
        given["overrides"] = {"text_dim": args.text_dim or 384}
    return given


def _option_name(field_name: str) -> str:
    """The CLI flag of a TrainOptions field (``warmup_steps`` -> ``--warmup``)."""
    flag = next((option for option, name in FIELD.items() if name == field_name), field_name)
    return "--" + flag.replace("_", "-")


def _same_path(a, b) -> bool:
    """The same file or folder, however it was spelled."""
    import os

    try:
        return os.path.samefile(a, b)
    except OSError:
        return str(a) == str(b)


def _same(field_name: str, given, saved) -> bool:
    if field_name in ("data", "init_from") and given is not None and saved is not None:
        return _same_path(given, saved)
    if field_name == "overrides":
        return dict(given or {}) == dict(saved or {})
    return given == saved


def resumed_options(run: Path, given: dict) -> dict:
    """The options of the run in ``run`` (from its ``last.pt``), with the explicitly ``given`` ones
    checked against them: one that differs (other than MAY_CHANGE) is refused, naming the option."""
    from intergen_phys.model.checkpoint import read_checkpoint
    from intergen_phys.train import TrainError

    last = run / "last.pt"
    if not last.is_file():
        raise TrainError("nothing to resume: no last.pt", run)
    training = read_checkpoint(last).get("training")
    if training is None:
        raise TrainError("has no training state (an inference export?); cannot resume", last)
    saved = dict(training["options"])
    for field_name, value in given.items():
        if field_name not in MAY_CHANGE and not _same(field_name, value, saved.get(field_name)):
            raise TrainError(f"{_option_name(field_name)} {value!r} differs from the run being resumed "
                             f"({saved.get(field_name)!r}); leave it out to keep the run's", last)
    return {**saved, **{k: v for k, v in given.items() if k in MAY_CHANGE}, "out": str(run)}


def train(args: argparse.Namespace) -> int:
    from intergen_phys.train import Trainer, TrainError, TrainingInterrupted, TrainOptions

    given = _given(args)
    if args.resume:
        run = args.resume if isinstance(args.resume, str) else args.out
        if run is None:
            raise TrainError("--resume needs the run folder: --resume RUN (or --out RUN --resume)")
        if args.out is not None and isinstance(args.resume, str) and not _same_path(args.out, args.resume):
            raise TrainError(f"--out {args.out} and --resume {args.resume} name different runs")
        args.out = run
        check_run_folder(args)
        fields = resumed_options(Path(run), given)
    else:
        missing = [flag for flag, value in (("--data", args.data), ("--out", args.out)) if value is None]
        if missing:
            raise TrainError(f"a new run needs {' and '.join(missing)} (or --resume RUN to continue one)")
        check_run_folder(args)
        fields = {FIELD.get(k, k): v for k, v in DEFAULTS.items()}
        fields.update(given, out=args.out)
    if fields.get("init_from") and not Path(fields["init_from"]).is_file():
        raise TrainError("--init-from: no such checkpoint", fields["init_from"])
    known = set(TrainOptions.__dataclass_fields__)
    options = TrainOptions(**{k: v for k, v in fields.items() if k in known})
    trainer = Trainer(options)
    try:
        result = trainer.run(resume=bool(args.resume), stop_after=args.stop_after)
    except TrainingInterrupted as stopped:
        if trainer.rank == 0:
            wrote(stopped.checkpoint, f"step {stopped.step}; continue with --resume {options.out}")
        raise
    if result["last_losses"] and result["rank"] == 0:  # one summary line, not one per process
        print(f"{result['steps']} steps in {result['seconds']:.1f} s; last total loss "
              f"{result['last_losses']['total']:.4f}; checkpoints in {options.out}")
    return EXIT_OK

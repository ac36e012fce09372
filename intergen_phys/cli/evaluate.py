"""``intergen-phys eval`` (the InterHuman protocol with physics columns) and ``intergen-phys train-evaluator``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from intergen_phys.cli.common import (
    EXIT_OK,
    check_output_folder,
    check_run_folder,
    normalizer_from_args,
    positive,
    wrote,
)
from intergen_phys.errors import IntergenPhysError
from intergen_phys.model.schedule import DDIM_STEPS, FAST_STEPS, SOLVERS


def register(sub) -> None:
    from intergen_phys.physics.project import STRENGTHS
    from intergen_phys.sampling.projection import DEFAULT_FINISH, FINISHES

    p = sub.add_parser("eval", help="the InterHuman evaluation (R-precision, FID, MM-Dist, Diversity, MModality "
                                    "with the InterCLIP evaluator) beside the physics audit, plain and projected")
    p.add_argument("--evaluator", required=True, help="an official interclip.ckpt or one from train-evaluator")
    p.add_argument("--data", required=True, help="InterHuman layout folder (e.g. from `data build-cmu`)")
    p.add_argument("--out", required=True, help="folder: eval.md, eval.json, replications/ (a rerun resumes)")
    p.add_argument("--checkpoint", help="the generator (default: the shipped demo)")
    p.add_argument("--mean", help="official checkpoint: global_mean.npy")
    p.add_argument("--std", help="official checkpoint: global_std.npy")
    p.add_argument("--split", default="test", help="the split evaluated (default test, as officially)")
    p.add_argument("--replications", type=int, default=20, help="default 20 (official)")
    p.add_argument("--batch-size", type=int, default=96, help="R-precision batch (default 96, official)")
    p.add_argument("--mm-samples", type=int, default=100, help="MModality texts (default 100)")
    p.add_argument("--mm-repeats", type=int, default=30, help="generations per MModality text (default 30)")
    p.add_argument("--mm-times", type=int, default=10, help="MModality pairs (default 10)")
    p.add_argument("--diversity-times", type=int, default=300, help="Diversity pairs (default 300)")
    p.add_argument("--steps", type=int, default=None,
                   help=f"solver steps (default {DDIM_STEPS} with ddim, {FAST_STEPS} with dpm++2m)")
    p.add_argument("--solver", choices=SOLVERS, default="ddim", help="ddim (official, default) or dpm++2m")
    p.add_argument("--guidance", type=float, default=3.5)
    p.add_argument("--project", default="end4",
                   help="comma-separated projection schedules, one row each beside plain (default end4; none: "
                        "plain only)")
    p.add_argument("--strength", choices=STRENGTHS, default=STRENGTHS[0])
    p.add_argument("--finish", choices=FINISHES, default=DEFAULT_FINISH,
                   help=f"what the last projected step ends with (rigid or none; default {DEFAULT_FINISH})")
    p.add_argument("--sample-batch", type=int, default=8, help="prompts per network call (default 8)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-physics", action="store_true", help="text metrics only")
    p.set_defaults(func=evaluate)

    p = sub.add_parser("train-evaluator", help="train an InterCLIP evaluator (the official contrastive objective)")
    p.add_argument("--data", required=True, help="InterHuman layout folder (its train split)")
    p.add_argument("--out", required=True, help="run folder: last.pt, evaluator.pt, log.jsonl")
    p.add_argument("--config", default="small", choices=("small", "official"),
                   help="sizes: small (this machine) or official (configs/eval_model.yaml)")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--warmup", type=int, default=100)
    p.add_argument("--max-length", type=int, default=120, help="window length in frames (default 120)")
    p.add_argument("--save-every", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true")
    p.add_argument("--stop-after", type=int, help="stop (with a checkpoint) after this many steps in total")
    p.set_defaults(func=train_evaluator)


def _schedules(text: str, steps: int) -> tuple[str, ...]:
    from intergen_phys.sampling.projection import parse_schedule

    names = tuple(s.strip() for s in text.split(",") if s.strip())
    if names == ("none",):
        return ()
    for name in names:
        if name == "none":
            raise IntergenPhysError("--project: none stands alone (the plain row is always there)")
        parse_schedule(name, steps)
    if len(set(names)) != len(names):
        raise IntergenPhysError(f"--project lists a schedule twice: {text}")
    return names


def evaluate(args: argparse.Namespace) -> int:
    from intergen_phys.cli.sample import solver_from_args
    from intergen_phys.data.interhuman import InterHumanDataset
    from intergen_phys.evaluation.protocol import EvalOptions, check_data, run_protocol, table_markdown
    from intergen_phys.fileio import atomic_write_text
    from intergen_phys.model.schedule import check_steps

    out = check_output_folder(args.out)
    args.solver, args.steps = solver_from_args(args)
    for name in ("replications", "batch_size", "mm_samples", "mm_times", "diversity_times", "steps",
                 "sample_batch"):
        positive(name.replace("_", "-"), getattr(args, name), minimum=1)
    positive("seed", args.seed, strict=False)
    check_steps(args.steps, args.solver)
    options = EvalOptions(split=args.split, batch_size=args.batch_size, replications=args.replications,
                          mm_samples=args.mm_samples, mm_repeats=args.mm_repeats, mm_times=args.mm_times,
                          diversity_times=args.diversity_times, steps=args.steps, solver=args.solver,
                          guidance=args.guidance, projections=_schedules(args.project, args.steps),
                          strength=args.strength, finish=args.finish, sample_batch=args.sample_batch,
                          seed=args.seed,
                          physics=not args.no_physics)
    options.check()
    normalizer = normalizer_from_args(args)
    if not Path(args.evaluator).is_file():
        raise IntergenPhysError("--evaluator: no such file", args.evaluator)
    # the data before any model loads: a missing split or too few items fail at once
    check_data(InterHumanDataset(args.data, args.split, mirror_augment=False), options, args.data)
    from intergen_phys.evaluation.interclip import load_evaluator
    from intergen_phys.sampling.sampler import Sampler

    evaluator = load_evaluator(args.evaluator)
    sampler = Sampler.from_checkpoint(args.checkpoint, normalizer)
    sampler.projection_workers = args.threads  # a batch's projections side by side on the threads' cores
    model_name = str(args.checkpoint or "the shipped demo checkpoint")
    result = run_protocol(sampler, evaluator, args.data, out, options, model_name, str(args.evaluator))
    header = (f"# Evaluation: {model_name} on {args.data} ({args.split} split, "
              f"{result['motions_per_replication']} motions per replication), evaluator {args.evaluator}")
    markdown = table_markdown(result["table"], options, header)
    atomic_write_text(out / "eval.json", json.dumps(result, indent=2) + "\n")
    wrote(out / "eval.json")
    atomic_write_text(out / "eval.md", markdown)
    wrote(out / "eval.md")
    print(markdown)
    return EXIT_OK


def train_evaluator(args: argparse.Namespace) -> int:
    from intergen_phys.evaluation.train import EvaluatorOptions, EvaluatorTrainer
    from intergen_phys.train import TrainingInterrupted

    check_run_folder(args)
    options = EvaluatorOptions(data=args.data, out=args.out, config=args.config, steps=args.steps,
                               batch_size=args.batch_size, lr=args.lr, warmup_steps=args.warmup,
                               max_length=args.max_length, save_every=args.save_every, seed=args.seed)
    trainer = EvaluatorTrainer(options)
    try:
        result = trainer.run(resume=args.resume, stop_after=args.stop_after)
    except TrainingInterrupted as stopped:
        wrote(stopped.checkpoint, f"step {stopped.step}; continue with --resume")
        raise
    if (Path(args.out) / "evaluator.pt").exists() and result["steps"] >= options.steps:
        wrote(Path(args.out) / "evaluator.pt", f"{result['steps']} steps, last loss "
                                               f"{result['last_losses'].get('total', float('nan')):.4f}")
    print(f"{result['steps']} steps in {result['seconds']:.1f} s; checkpoints in {args.out}")
    return EXIT_OK

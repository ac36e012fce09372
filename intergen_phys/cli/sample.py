"""``intergen-phys sample``: text to two-person clips."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from intergen_phys.cli.common import (
    EXIT_OK,
    EXIT_PARTIAL,
    add_force_option,
    add_projection_options,
    check_output_file,
    check_output_folder,
    load_clip_arg,
    normalizer_from_args,
    positive,
    projection_from_args,
    refuse_existing,
    slug,
    wrote,
)
from intergen_phys.errors import DivergedError, IntergenPhysError, ParameterError
from intergen_phys.model.schedule import DDIM_STEPS, FAST_STEPS, SOLVERS
from intergen_phys.motion.world_check import check_world


def register(sub) -> None:
    p = sub.add_parser("sample", help="generate two-person clips from text (physics-projected by default: "
                                      "--project none for the plain model output)")
    p.add_argument("prompts", nargs="*", help="text prompt(s)")
    p.add_argument("--checkpoint", help="project checkpoint or official intergen.ckpt (default: the shipped demo)")
    p.add_argument("--out", required=True, help="OUT.npz for one prompt, or a folder (one clip per prompt)")
    p.add_argument("--batch-file", help="a text file with one prompt per line")
    p.add_argument("--frames", type=int,
                   help="frames at 30 fps (default: the given clip's length with --given, else the model's "
                        "training window, 120 for the shipped model); longer than the window: overlapping windows")
    p.add_argument("--seed", type=int, default=0, help="prompt i uses seed+i (default 0)")
    p.add_argument("--steps", type=int, default=None,
                   help=f"solver steps (default {DDIM_STEPS} with ddim, {FAST_STEPS} with dpm++2m)")
    p.add_argument("--solver", choices=SOLVERS, default=None,
                   help="ddim (the official sampler, default) or dpm++2m (DPM-Solver++(2M): DDIM-50's quality in "
                        f"{FAST_STEPS} steps, README 'Fewer steps')")
    p.add_argument("--guidance", type=float, default=3.5, help="classifier-free guidance scale (default 3.5)")
    p.add_argument("--batch-size", type=int, default=8, help="prompts per network call (default 8)")
    p.add_argument("--precision", choices=["fp32", "bf16", "int8", "auto"], default=None,
                   help="the network's arithmetic: fp32 (default), bf16, int8 (dynamic quantisation of the Linear "
                        "layers) or auto (the fastest this CPU runs natively; recorded in the clip's meta)")
    p.add_argument("--fast", action="store_true",
                   help=f"--solver dpm++2m --steps {FAST_STEPS} --precision auto (each overridable by its own flag)")
    p.add_argument("--bf16", action="store_true", help="--precision bf16 (warns where the CPU emulates bf16)")
    add_projection_options(p, "end4")
    p.add_argument("--mean", help="official checkpoint: global_mean.npy")
    p.add_argument("--std", help="official checkpoint: global_std.npy")
    c = p.add_argument_group("interaction control (sampling/controls.py; frames are output frames)")
    c.add_argument("--given", help="a clip (or any convertible input): hold one of its persons, generate the other")
    c.add_argument("--given-person", type=int, choices=(1, 2), default=1,
                   help="which person of --given is held, and its place in the output (default 1)")
    c.add_argument("--targets", help="pelvis targets: JSON list or CSV with frame, person (1|2), x, z[, yaw] "
                                     "(metres, radians, the output's world frame)")
    c.add_argument("--approach", help="D@A:B: pelvises D m apart, facing each other, from frame A to B")
    c.add_argument("--keyframes", help="a two-person clip whose poses are held at the frames of --at")
    c.add_argument("--at", help="keyframe frames, e.g. 0,45,90")
    c.add_argument("--window", type=int, help="long sequences: frames per window (default: the model's)")
    c.add_argument("--overlap", type=int, help="long sequences: frames each window shares with the previous "
                                               "(default a quarter window)")
    c.add_argument("--timeline", help="long sequences: a text per frame range, lines 'A:B text' or a JSON list of "
                                      "{start, end, text} (instead of a prompt)")
    p.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                   help="sample the prompts' batches as Ray tasks: alone, on a Ray instance started here with "
                        "--workers CPUs; with an address (auto, ray://host:10001, host:6379), on that cluster. "
                        "One model load per worker; the same files as without (the ray extra)")
    p.add_argument("--workers", type=int, default=None,
                   help="with --ray: sampling workers, one CPU and one thread each (default: the cores this process "
                        "may use on a Ray instance started here, the cluster's CPUs otherwise)")
    add_force_option(p)
    p.set_defaults(func=sample)

#: The longest clip sampled without --force (frames at 30 fps: 2 minutes). Each window of the
#: shipped model takes seconds; a clip of 1,000,000 frames would run for hours.
MAX_FRAMES = 3600
#: Print the estimated sampling time before starting when it exceeds this (s); estimate only jobs
#: of at least ESTIMATE_FROM_CALLS network calls.
ESTIMATE_ABOVE_S, ESTIMATE_FROM_CALLS = 30.0, 50


def output_paths(out: Path, texts: list[str]) -> list[Path]:
    """Where ``sample`` writes clip i of ``texts``: ``out`` itself for an ``.npz``, else
    ``out/iii_slug.npz``."""
    if out.suffix:
        return [out]
    return [out / f"{i:03d}_{slug(text)}.npz" for i, text in enumerate(texts)]


def controls_from_args(args: argparse.Namespace):
    """The controls the flags ask for, every file read and checked (before the model loads)."""
    from intergen_phys.sampling.controls import (
        Controls,
        HeldPerson,
        Keyframes,
        parse_approach,
        parse_frames,
        read_targets,
    )

    held = None
    if args.given:
        given = load_clip_arg(args.given)
        for warning in check_world(given.joints, args.given):  # wrong units or axes: an error
            print(f"warning: {args.given}: {warning}", file=sys.stderr)
        if abs(given.fps - 30.0) > 1e-6:
            print(f"notice: {args.given} is at {given.fps:g} fps: the held person is resampled to 30 fps "
                  f"({given.num_frames} -> {round(given.num_frames * 30.0 / given.fps)} frames)", file=sys.stderr)
        held = HeldPerson.from_clip(given, args.given_person - 1)
    keyframes = None
    if bool(args.keyframes) != bool(args.at):
        raise IntergenPhysError("--keyframes and --at go together")
    if args.keyframes:
        keyframes = Keyframes.from_clip(load_clip_arg(args.keyframes), parse_frames(args.at))
    return Controls(held=held, targets=read_targets(args.targets) if args.targets else (),
                    approach=parse_approach(args.approach) if args.approach else None, keyframes=keyframes)


def solver_from_args(args: argparse.Namespace) -> tuple[str, int]:
    """``(solver, steps)`` from ``--solver``, ``--steps`` and ``--fast``: ``--fast`` means dpm++2m in
    :data:`FAST_STEPS` steps; a flag given explicitly wins; DDIM defaults to :data:`DDIM_STEPS`."""
    solver = getattr(args, "solver", None) or ("dpm++2m" if getattr(args, "fast", False) else "ddim")
    steps = args.steps if args.steps is not None else (DDIM_STEPS if solver == "ddim" else FAST_STEPS)
    return solver, steps


def precision_from_args(args: argparse.Namespace) -> str:
    """``--precision`` or ``--bf16`` (not both), else ``auto`` with ``--fast``, default fp32."""
    if args.precision is not None and args.bf16:
        raise IntergenPhysError("give one of --precision and --bf16, not both")
    return args.precision or ("bf16" if args.bf16 else "auto" if args.fast else "fp32")


def sample(args: argparse.Namespace) -> int:
    from intergen_phys.sampling.output_check import motion_problem
    from intergen_phys.sampling.precision import emulated_bf16_warning
    from intergen_phys.sampling.sampler import (
        Sampler,
        check_overlap,
        check_timeline,
        read_prompts_file,
        read_timeline,
        timeline_text,
    )
    from intergen_phys.text.base import check_prompts

    prompts = list(args.prompts)
    if args.batch_file:
        prompts += read_prompts_file(args.batch_file)
    timeline = read_timeline(args.timeline) if args.timeline else None
    if timeline and prompts:
        raise IntergenPhysError("give prompts or --timeline, not both")
    if args.ray and timeline:
        raise IntergenPhysError("--ray spreads prompts over workers; a --timeline is one clip: sample it without --ray")
    if args.workers is not None and not args.ray:
        raise IntergenPhysError("--workers goes with --ray (a local run uses --threads)")
    positive("workers", args.workers, minimum=1)
    if not prompts and not timeline:
        raise IntergenPhysError("give a prompt, --batch-file or --timeline")
    out = Path(args.out)
    single_file = out.suffix != ""
    if single_file:
        check_output_file(out, (".npz",))
    else:
        check_output_folder(out)
    if single_file and len(prompts) > 1:
        raise IntergenPhysError(f"{len(prompts)} prompts need a folder for --out, not a .npz file", out)
    texts = [timeline_text(timeline)] if timeline else prompts
    check_prompts(texts if not timeline else [t for _, _, t in timeline])  # before the model loads
    paths = output_paths(out, texts)
    refuse_existing(paths, args.force)
    solver, steps = check_sampling_arguments(args)
    if args.frames is not None and args.frames > MAX_FRAMES and not args.force:
        raise IntergenPhysError(f"--frames {args.frames} is more than {MAX_FRAMES} ({MAX_FRAMES // 30 // 60} min at "
                                f"30 fps), which takes long: pass --force to sample it anyway")
    controls = controls_from_args(args)
    projection = projection_from_args(args)
    precision = precision_from_args(args)
    sampler = Sampler.from_checkpoint(args.checkpoint, normalizer_from_args(args), precision=precision)
    sampler.projection_workers = args.threads  # a batch's projections side by side on the threads' cores
    warning = emulated_bf16_warning(sampler.precision)
    if warning:
        print(f"warning: {warning}", file=sys.stderr)
    if args.window is not None and args.window > sampler.window:
        raise ParameterError("window", f"{args.window} is longer than the {sampler.window} frames the model was "
                                       "trained on", args.checkpoint or "the shipped model")
    frames = args.frames
    if frames is None:
        frames = len(controls.held.joints) if controls.held is not None else (
            timeline[-1][1] if timeline else sampler.window)
    # Every control and the timeline checked against the clip's length before the estimate (which
    # times a network call) and the long work.
    controls.check(frames)
    if timeline:
        check_timeline(timeline, frames)
    if args.overlap is not None:  # as sample_long would, but before the estimate
        check_overlap(args.overlap, args.window or sampler.window)
    # Timing one network call is only worth it where the loops make many (a 50-step clip and up).
    many = len(texts) * steps >= ESTIMATE_FROM_CALLS or frames > sampler.window
    estimate = sampler.estimate_seconds(len(texts), frames, steps, args.batch_size, args.window,
                                        args.overlap, projection=projection) if many else 0.0
    if estimate > ESTIMATE_ABOVE_S:
        projected = f", projected {projection.schedule}" if projection is not None else ""
        print(f"estimated sampling time: about {estimate / 60:.1f} min ({len(texts)} clip(s) of {frames} frames, "
              f"{steps} {solver} steps{projected}; Ctrl-C keeps the clips already written)", file=sys.stderr)
    def long_clips(entries_of):
        for i, entries in enumerate(entries_of):
            try:
                yield sampler.sample_long(entries, frames, seed=args.seed + i, steps=steps,
                                          guidance=args.guidance, projection=projection, controls=controls,
                                          window=args.window, overlap=args.overlap, progress=True, solver=solver)
            except DivergedError as err:
                yield err

    if args.ray:  # each clip written as it finishes, in the order the workers finish them
        outcomes = ray_outcomes(args, sampler, prompts, frames, steps, solver, projection, controls)
    elif timeline:
        outcomes = enumerate(long_clips([timeline]))
    elif frames > (args.window or sampler.window):
        outcomes = enumerate(long_clips([[(0, frames, text)] for text in prompts]))
    else:  # each clip written as it finishes: Ctrl-C keeps the finished ones
        outcomes = enumerate(sampler.iter_sample(prompts, frames=frames, seed=args.seed, steps=steps,
                                                 guidance=args.guidance, batch_size=args.batch_size, progress=True,
                                                 projection=projection, controls=controls, overlap=args.overlap,
                                                 solver=solver))
    count, bad = 0, []
    for index, clip in outcomes:
        path = paths[index]
        if isinstance(clip, DivergedError | str):  # the reason it has no clip
            problem = str(clip)
        else:
            found = motion_problem(clip.joints, clip.fps)
            problem = f"the model diverged: {found}" if found else None
        if problem:  # the model diverged on this one: say so, write nothing for it, go on
            bad.append(path)
            print(f"bad item {path.name}: {problem}", file=sys.stderr)
            continue
        projected = "projected " + clip.meta["projection"]["schedule"] if "projection" in clip.meta else "plain"
        text = clip.text if len(clip.text) <= 80 else clip.text[:77] + "..."
        wrote(clip.save(path), f"{clip.num_frames} frames, {projected}, {clip.meta['seconds']:.1f} s: {text!r}")
        count += 1
    print(f"sampled {count} clip(s) into {out}" + (f"; {len(bad)} diverged and were not written" if bad else ""))
    return EXIT_PARTIAL if bad else EXIT_OK


def ray_outcomes(args: argparse.Namespace, sampler, prompts: list[str], frames: int, steps: int, solver: str,
                 projection, controls):
    """``(index, clip or reason)`` per prompt from Ray workers (:mod:`intergen_phys.sampling.ray_batch`),
    with a progress bar over the prompts."""
    from tqdm import tqdm

    from intergen_phys.sampling.ray_batch import SamplerSpec, plan_jobs, ray_sample
    from intergen_phys.threads import usable_cores, worker_environment

    jobs = plan_jobs(prompts, frames, sampler.window, args.batch_size, seed=args.seed, steps=steps, solver=solver,
                     guidance=args.guidance, projection=projection, controls=controls, window=args.window,
                     overlap=args.overlap)
    spec = SamplerSpec(args.checkpoint, args.mean, args.std, precision_from_args(args))
    workers = args.workers
    if workers is None and args.ray == "local":
        workers = usable_cores()
    with tqdm(total=len(prompts), desc="sample (ray)") as bar:
        for outcome in ray_sample(spec, jobs, args.ray, workers, env=worker_environment(1)):
            bar.update(1)
            yield outcome


def check_sampling_arguments(args: argparse.Namespace) -> tuple[str, int]:
    """The numbers of ``sample`` (and ``demo``), before anything loads; returns ``(solver, steps)``
    and sets ``args.solver`` and ``args.steps`` to them (the projection schedule reads the steps)."""
    from intergen_phys.model.schedule import check_steps
    from intergen_phys.sampling.sampler import check_guidance

    positive("frames", args.frames, minimum=2)
    solver, steps = solver_from_args(args)
    check_steps(steps, solver)
    args.solver, args.steps = solver, steps
    positive("batch-size", getattr(args, "batch_size", None), minimum=1)
    positive("seed", args.seed, strict=False)
    check_guidance(args.guidance)
    for name in ("window", "overlap"):
        positive(name, getattr(args, name, None), minimum=1)
    return solver, steps

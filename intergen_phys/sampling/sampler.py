"""Text-to-two-person-motion sampling: DDIM with classifier-free guidance, to clips.

Fast on CPU: the guided and unguided branches run as one batch, both persons of a block
run as one batched call (shared weights), everything under ``torch.inference_mode``, and
``dtype=torch.bfloat16`` runs the network in bf16 (the DDIM arithmetic stays float32).

Deterministic: the initial noise of prompt ``i`` comes from a generator seeded with
``seed + i``, so a prompt's clip does not depend on the batch it was sampled in (bitwise for
the same call; another batch split changes only float rounding, ~1e-7 m).
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from intergen_phys.errors import IntergenPhysError, ParameterError
from intergen_phys.fileio import read_option_text
from intergen_phys.formats.clip import Clip
from intergen_phys.model.checkpoint import LoadedModel, load_model
from intergen_phys.motion.heading import FloorFrame
from intergen_phys.motion.layout import FEATURE_DIM
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.motion.skeleton import FPS
from intergen_phys.sampling.controls import Controls, WindowPlan, plan_window
from intergen_phys.sampling.loop import X0Edit, check_solver, ddim_loop
from intergen_phys.sampling.output_check import check_motion
from intergen_phys.sampling.physics_hook import ProjectionHook
from intergen_phys.sampling.precision import resolve as resolve_precision
from intergen_phys.sampling.projection import Projection
from intergen_phys.text import TextEncoder, build_text_encoder, check_prompts
from intergen_phys.workers import WorkerPool

#: Frames of the synthetic pair on which :meth:`Sampler.projection_seconds` times a projection.
PROBE_FRAMES = 30

DEMO_CHECKPOINT = "demo.pt"
OFFICIAL_WINDOW = 300  # frames: the official max_gt_length


def demo_checkpoint_path() -> Path:
    """The demo checkpoint shipped inside the package (``intergen_phys/assets/demo.pt``)."""
    return Path(str(resources.files("intergen_phys") / "assets" / DEMO_CHECKPOINT))


def read_prompts_file(path: str | Path) -> list[str]:
    """One prompt per line; blank lines and lines starting with ``#`` are skipped."""
    path = Path(path)
    lines = read_option_text(path, "batch-file").splitlines()
    prompts = [ln.strip() for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    if not prompts:
        raise IntergenPhysError("the prompts file holds no prompts", path)
    return prompts


def read_timeline(path: str | Path) -> list[tuple[int, int, str]]:
    """A text per frame range: lines ``A:B text`` (``#`` comments) or a JSON list of
    ``{"start": A, "end": B, "text": ...}``."""
    import json

    path = Path(path)
    text = read_option_text(path, "timeline")
    try:
        if path.suffix.lower() == ".json":
            entries = [(int(e["start"]), int(e["end"]), str(e["text"])) for e in json.loads(text)]
        else:
            entries = []
            for line in text.splitlines():
                if line.strip() and not line.lstrip().startswith("#"):
                    span, _, prompt = line.strip().partition(" ")
                    start, end = span.split(":")
                    entries.append((int(start), int(end), prompt.strip()))
    except (ValueError, KeyError, TypeError, json.JSONDecodeError) as err:
        raise ParameterError("timeline", f"not a timeline ({err}); lines look like '0:120 two people walk'",
                             path) from None
    if not entries:
        raise ParameterError("timeline", "holds no entries", path)
    return entries


class Sampler:
    """A loaded model, its text encoder and normaliser, ready to turn prompts into clips."""

    def __init__(self, loaded: LoadedModel, text_encoder: TextEncoder | None = None,
                 dtype: torch.dtype = torch.float32, device: str = "cpu", precision: str | None = None,
                 projection_workers: int = 1) -> None:
        """``precision``: ``fp32``, ``bf16``, ``int8`` or ``auto`` (:mod:`.precision`: the fastest
        this CPU runs natively); without it ``dtype`` decides (``torch.bfloat16``: bf16).
        ``projection_workers`` (:attr:`projection_workers`): processes that project a batch's
        samples side by side; 1 projects them in this process."""
        if loaded.normalizer is None:
            raise IntergenPhysError("the official checkpoint carries no normaliser: pass the official "
                                    "global_mean.npy and global_std.npy as a normalizer")
        self.loaded = loaded
        self.device = torch.device(device)
        self.text = text_encoder or build_text_encoder(loaded.text_encoder, dim=loaded.text_dim, device=device,
                                                       clip_state=loaded.clip_state)
        if self.text.dim != loaded.config.text_dim:
            raise IntergenPhysError(f"text encoder {self.text.name!r} gives {self.text.dim}-d embeddings, the "
                                    f"model expects text_dim {loaded.config.text_dim}")
        self.normalizer: Normalizer = loaded.normalizer
        model = loaded.model.to(self.device).eval()
        requested = precision or ("bf16" if dtype == torch.bfloat16 else "fp32")
        # ``auto`` times one call at a sampling batch: both persons and the guided pair, a window.
        example = (torch.zeros(2, min(self.window, 120), 2 * FEATURE_DIM, device=self.device),
                   torch.zeros(2, dtype=torch.long, device=self.device),
                   torch.zeros(2, loaded.config.text_dim, device=self.device))
        self.precision, self.net = resolve_precision(requested, model, example)
        self.dtype = torch.bfloat16 if self.precision.precision == "bf16" else torch.float32
        #: Worker processes for the physics projection of a batch (at most one per sample; the CLI
        #: gives ``--threads``). The projection is single-threaded NumPy/MuJoCo/QP work between two
        #: network calls, so on N cores N samples are projected at once; each worker is spawned,
        #: so a script that samples with more than 1 needs the ``if __name__ == "__main__":`` guard.
        self.projection_workers = projection_workers
        self._workers: WorkerPool | None = None

    def close(self) -> None:
        """End the projection's worker processes (they are started again when needed)."""
        if self._workers is not None:
            self._workers.close()
            self._workers = None

    def _projection_pool(self, batch: int) -> WorkerPool | None:
        """The worker pool that projects a batch of ``batch`` samples; ``None``: in this process."""
        workers = min(int(self.projection_workers), batch)
        if workers < 2:
            return None
        if self._workers is None or self._workers.workers != workers:
            self.close()
            self._workers = WorkerPool(workers)
            # spawned now, importing the projection while the network runs its first steps
            self._workers.warm("intergen_phys.sampling.projection")
        return self._workers

    @classmethod
    def from_checkpoint(cls, path: str | Path | None = None, normalizer: Normalizer | None = None,
                        dtype: torch.dtype = torch.float32, device: str = "cpu",
                        precision: str | None = None) -> Sampler:
        """``path`` defaults to the shipped demo checkpoint."""
        path = Path(path) if path is not None else demo_checkpoint_path()
        return cls(load_model(path, normalizer), dtype=dtype, device=device, precision=precision)

    def noise(self, count: int, frames: int, seed: int) -> torch.Tensor:
        rows = [torch.randn(frames, 2 * FEATURE_DIM, generator=torch.Generator().manual_seed(seed + i))
                for i in range(count)]
        return torch.stack(rows).to(self.device)

    @property
    def window(self) -> int:
        """The longest clip the model was trained on (frames): longer clips are sampled as
        overlapping windows. The checkpoint's ``info.max_length``, else the official 300."""
        return int((self.loaded.info or {}).get("max_length") or OFFICIAL_WINDOW)

    def sample_features(self, prompts: Sequence[str], frames: int = 210, seed: int = 0, steps: int = 50,
                        guidance: float = 3.5, projection: X0Edit | None = None, noise: torch.Tensor | None = None,
                        inpaint: tuple[torch.Tensor, torch.Tensor] | None = None, edit: X0Edit | None = None,
                        progress: bool = False, solver: str = "ddim") -> torch.Tensor:
        """De-normalised features ``(N, 2, frames, 262)`` (metres, the model's frame) for ``prompts``;
        ``progress`` shows a bar over the steps; ``solver``: ``ddim`` or ``dpm++2m`` (:mod:`.loop`)."""
        prompts = check_prompts(prompts)
        check_length(frames, steps)
        check_solver(solver)
        with torch.inference_mode():
            cond = self.text.encode(prompts).to(self.device)
            x_t = self.noise(len(prompts), frames, seed) if noise is None else noise
            # The finish bounds its feet by the sample without projection: the loop runs that chain too.
            reference = projection.unprojected_from if isinstance(projection, ProjectionHook) else None
            x0 = ddim_loop(self.net, cond, x_t, steps=steps, guidance=guidance, inpaint=inpaint, edit=edit,
                           projection=projection, progress=progress, solver=solver, unprojected_from=reference,
                           unprojected=None if reference is None else projection.take_unprojected)
        features = x0.float().cpu().reshape(len(prompts), frames, 2, FEATURE_DIM).permute(0, 2, 1, 3)
        return self.normalizer.denormalize(features)

    def _window(self, prompts: list[str], frames: int, seed: int, steps: int, guidance: float,
                projection: Projection | None, controls: Controls, overlap: np.ndarray | None = None,
                progress: bool = False, solver: str = "ddim",
                ) -> tuple[np.ndarray, np.ndarray, WindowPlan, ProjectionHook | None, float]:
        """One window for ``prompts``: world joints and features, its plan, its hook, seconds per prompt."""
        plan = plan_window(controls, frames, self.normalizer, len(prompts), overlap)
        slides_persons = bool(controls.targets) or controls.keyframes is not None
        if projection is not None and projection.finishes_rigid and slides_persons:
            # Targets and keyframes move whole persons, sliding their feet: the rigid solve's
            # planted feet would hold them back (measured on an approach before the finish held
            # placed pelvises: missed by 0.35 m on average), so such a window keeps the steps'
            # strength alone. An approach the finish keeps (``plan.placement``).
            projection = replace(projection, finish="none")
        hook = None
        if projection is not None:
            pool = self._projection_pool(len(prompts)) if projection.step_indices(steps) else None
            hook = ProjectionHook(self.normalizer, projection, steps, FPS, held=plan.held,
                                  fixed=plan.fixed_frames(frames), pool=pool, placement=plan.placement)
        began = time.perf_counter()
        feats = self.sample_features(prompts, frames, seed, steps, guidance, hook, inpaint=plan.inpaint,
                                     edit=plan.edit, progress=progress, solver=solver).numpy()
        joints, world = plan.finish(feats)
        return joints, world, plan, hook, (time.perf_counter() - began) / len(prompts)

    def estimate_seconds(self, clips: int, frames: int, steps: int = 50, batch_size: int = 8,
                         window: int | None = None, overlap: int | None = None,
                         projection: Projection | None = None) -> float:
        """About how long sampling ``clips`` clips of ``frames`` frames takes here (s): one guided
        network call timed on this machine, times the calls the DDIM loops make, plus, with a
        ``projection``, its scheduled steps and finish per sample and window
        (:meth:`projection_seconds`), a batch's samples side by side on
        :attr:`projection_workers` (controls not counted)."""
        window = min(window or self.window, self.window)
        if frames > window:
            overlap = window // 4 if overlap is None else overlap
            windows = 1 + -(-(frames - window) // max(window - overlap, 1))
            calls, length, batch = clips * windows * steps, window, 1
        else:
            windows, batch = 1, min(batch_size, clips)
            calls, length = -(-clips // batch) * steps, frames
        projecting = 0.0
        if projection is not None and projection.finishes_rigid and projection.step_indices(steps):
            # the unprojected chain beside the projected one, from the first projected step
            calls += calls // steps * (max(projection.step_indices(steps)) + 1)
        if projection is not None and projection.step_indices(steps):
            side_by_side = max(min(int(self.projection_workers), batch), 1)
            batches = -(-clips // batch) * windows
            projecting = batches * -(-batch // side_by_side) * self.projection_seconds(projection, length, steps)
        x = torch.zeros(2 * batch, length, 2 * FEATURE_DIM, device=self.device)
        t = torch.zeros(2 * batch, dtype=torch.long, device=self.device)
        cond = torch.zeros(2 * batch, self.loaded.config.text_dim, device=self.device)
        with torch.inference_mode():
            self.net(x, t, cond)  # warm-up: the first call allocates
            began = time.perf_counter()
            self.net(x, t, cond)
        return calls * (time.perf_counter() - began) + projecting

    @staticmethod
    def projection_seconds(projection: Projection, frames: int, steps: int = 50) -> float:
        """About how long ``projection`` takes for one sample of ``frames`` frames in ``steps``
        DDIM steps (s): each strength timed here once on a synthetic pair walking side by side
        (:data:`PROBE_FRAMES` frames), scaled by the frames (the passes and the rigid solve work
        frame by frame), times the scheduled steps, plus the finish."""
        from intergen_phys.data.synthetic import walk
        from intergen_phys.physics.project import project

        pair = np.stack([walk(PROBE_FRAMES), walk(PROBE_FRAMES, start=(1.0, 0.0), phase=np.pi)]).astype(np.float64)

        def timed(params) -> float:
            began = time.perf_counter()
            project(pair, FPS, params)
            return (time.perf_counter() - began) * frames / PROBE_FRAMES

        total = len(projection.step_indices(steps)) * timed(projection.params)
        if projection.finishes_rigid:
            total += timed(projection.finish_params)
        return total

    def _meta(self, seed: int, steps: int, guidance: float, seconds: float, solver: str) -> dict:
        return {"source": "intergen-phys sample", "seed": seed, "steps": steps, "solver": solver, "guidance": guidance,
                "model": self.loaded.info or {}, "text_encoder": self.text.name,
                "dtype": str(self.dtype).replace("torch.", ""), "precision": self.precision.as_meta(),
                "seconds": round(seconds, 3)}

    def sample(self, prompts: Sequence[str], frames: int | None = None, seed: int = 0, steps: int = 50,
               guidance: float = 3.5, batch_size: int = 8, progress: bool = False,
               projection: Projection | None = None, controls: Controls | None = None,
               overlap: int | None = None, solver: str = "ddim") -> list[Clip]:
        """One clip per prompt (joints from feature dims 0:66, features kept, both in the output's
        world frame: see :mod:`intergen_phys.sampling.controls`).

        ``projection`` projects the predicted clean motion toward physical plausibility at its
        scheduled steps (:mod:`intergen_phys.sampling.projection`); its per-step diagnostics
        go to the clip's ``meta["projection"]``. ``controls`` hold a partner, place the pelvises
        or set keyframes; how well each was met goes to ``meta["controls"]``. ``frames`` (default:
        the model's window, as the CLI's ``--frames``) beyond :attr:`window` are sampled as
        overlapping windows (:meth:`sample_long`, ``overlap`` frames, default a quarter window).
        ``solver``: ``ddim`` (official, default) or ``dpm++2m`` (the same quality in fewer ``steps``:
        README "Fewer steps"). :meth:`iter_sample` yields the same clips one by one as they finish.
        """
        return list(self.iter_sample(prompts, frames, seed, steps, guidance, batch_size, progress, projection,
                                     controls, overlap, solver))

    def iter_sample(self, prompts: Sequence[str], frames: int | None = None, seed: int = 0, steps: int = 50,
                    guidance: float = 3.5, batch_size: int = 8, progress: bool = False,
                    projection: Projection | None = None, controls: Controls | None = None,
                    overlap: int | None = None, solver: str = "ddim") -> Iterator[Clip]:
        """The clips of :meth:`sample`, each yielded as soon as its batch (or long clip) is done, so
        a caller can write it before the next starts (an interrupted batch keeps what finished).
        Every argument is checked here, before the first clip is sampled."""
        prompts = check_prompts(prompts)
        controls = controls or Controls()
        frames = self.window if frames is None else frames
        check_length(frames, steps)
        check_guidance(guidance)
        check_solver(solver)
        if batch_size < 1:
            raise ParameterError("batch_size", f"must be >= 1, got {batch_size}")
        if not isinstance(self.projection_workers, int) or self.projection_workers < 1:
            raise ParameterError("projection_workers", f"must be an integer >= 1, got {self.projection_workers!r}")
        if projection is not None:
            projection.step_indices(steps)  # a bad schedule fails before any work
        controls.check(frames)
        return self._iter_checked(prompts, frames, seed, steps, guidance, batch_size, progress, projection, controls,
                                  overlap, solver)

    def _iter_checked(self, prompts, frames, seed, steps, guidance, batch_size, progress, projection, controls,
                      overlap, solver) -> Iterator[Clip]:
        if frames > self.window:
            for i, p in enumerate(prompts):
                yield self.sample_long([(0, frames, p)], frames, seed + i, steps, guidance, projection, controls,
                                       overlap=overlap, progress=progress, solver=solver)
            return
        starts = range(0, len(prompts), batch_size)
        for start in tqdm(starts, desc="sample", disable=not progress or len(starts) < 2):
            chunk = prompts[start:start + batch_size]
            joints, world, plan, hook, seconds = self._window(chunk, frames, seed + start, steps, guidance, projection,
                                                              controls, progress=progress, solver=solver)
            for i, text in enumerate(chunk):
                meta = self._meta(seed + start + i, steps, guidance, seconds, solver)
                if hook is not None and hook.schedule:
                    meta["projection"] = {"schedule": projection.schedule, "strength": hook.params.strength,
                                          "finish": hook.finish,
                                          **(projection.finish_settings if hook.finish == "rigid" else {}),
                                          "steps": hook.diagnostics.get(i, [])}
                if not controls.empty:
                    meta["controls"] = plan.report(joints[i])
                yield Clip(joints=joints[i], fps=FPS, text=text, features=world[i], meta=meta)

    def sample_long(self, timeline: Sequence[tuple[int, int, str]], frames: int, seed: int = 0, steps: int = 50,
                    guidance: float = 3.5, projection: Projection | None = None, controls: Controls | None = None,
                    window: int | None = None, overlap: int | None = None, progress: bool = False,
                    solver: str = "ddim") -> Clip:
        """One clip of ``frames`` frames from overlapping windows.

        ``timeline``: ``(start, end, prompt)`` entries covering the clip; each window is sampled
        with the prompt at its middle frame. Window ``w`` starts at ``w * (window - overlap)``
        (the last one ends at ``frames``); its first ``overlap`` frames are the previous
        window's last ones, held by inpainting (both persons, every dimension) in the new
        window's own canonical frame (person 1, or the held person, at the window's first
        frame), so each window continues the last; the other controls act window by window.
        A window whose motion no person can make (:mod:`.output_check`) raises
        :class:`~intergen_phys.errors.DivergedError` naming it.
        """
        controls = controls or Controls()
        window = window or self.window
        overlap = window // 4 if overlap is None else overlap
        check_overlap(overlap, window)
        if window > self.window:
            raise ParameterError("window", f"{window} is longer than the model's {self.window} frames")
        timeline = check_timeline(timeline, frames)
        controls.check(frames)
        check_solver(solver)
        starts = list(range(0, max(frames - window, 0) + 1, window - overlap))
        if starts[-1] + window < frames:
            starts.append(frames - window)
        joints = np.zeros((2, frames, 22, 3))
        world = np.zeros((2, frames, FEATURE_DIM), dtype=np.float32)
        reports, diagnostics, finishes, seconds = [], [], [], 0.0
        for w, start in enumerate(tqdm(starts, desc="windows", disable=not progress or len(starts) < 2)):
            held = None if w == 0 else world[:, start:start + min(overlap, starts[w - 1] + window - start)]
            text = prompt_at(timeline, start + window // 2)
            out_j, out_f, plan, hook, spent = self._window([text], window, seed + 1000 * w, steps, guidance,
                                                           projection, controls.window(start, window), held,
                                                           solver=solver)
            # A window that ran away fails here, naming itself, before the next one builds on it.
            check_motion(out_j[0], FPS, f"window {w + 1} of {len(starts)} (frames {start}-{start + window - 1})",
                         first_frame=start)
            joints[:, start:start + window], world[:, start:start + window] = out_j[0], out_f[0]
            seconds += spent
            reports.append({"start": start, "text": text, **(plan.report(out_j[0]) if not plan.controls.empty
                                                             else {})})
            if hook is not None:
                diagnostics += hook.diagnostics.get(0, [])
                finishes.append(hook.finish)
        meta = self._meta(seed, steps, guidance, seconds, solver)
        meta["long"] = {"window": window, "overlap": overlap, "windows": reports, **seams(joints, starts, overlap)}
        if projection is not None:
            meta["projection"] = {"schedule": projection.schedule, "strength": projection.params.strength,
                                  "finish": "+".join(sorted(set(finishes))) or "none",
                                  **(projection.finish_settings if "rigid" in finishes else {}),
                                  "steps": diagnostics}
        if not controls.empty:
            meta["controls"] = WindowPlan(FloorFrame(), (), None, None, controls).report(joints)
        return Clip(joints=joints, fps=FPS, text=timeline_text(timeline),
                    features=world, meta=meta)


def timeline_text(timeline: Sequence[tuple[int, int, str]]) -> str:
    """A long clip's text: its timeline's prompts, each once, in order, joined by `` | ``."""
    return " | ".join(dict.fromkeys(t for _, _, t in timeline))


def check_guidance(guidance: float) -> None:
    """The classifier-free guidance scale: a number >= 0 (0 the unconditional model, 1 the
    conditional one without guidance; below 0 pushes away from the text)."""
    if not np.isfinite(guidance) or guidance < 0:
        raise ParameterError("guidance", f"must be a number >= 0 (1 = no guidance, 3.5 the default), got {guidance}")


def check_overlap(overlap: int, window: int) -> None:
    """A long sequence's ``overlap``: frames each window shares with the previous, 1..window-1."""
    if not 0 < overlap < window:
        raise ParameterError("overlap", f"must be in 1..{window - 1} (less than the window of {window}), "
                             f"got {overlap}")


def check_length(frames: int, steps: int) -> None:
    if frames < 2:
        raise ParameterError("frames", f"must be >= 2, got {frames}")
    if not 1 <= steps <= 1000:
        raise ParameterError("steps", f"must be in 1..1000, got {steps}")


def check_timeline(timeline: Sequence[tuple[int, int, str]], frames: int) -> list[tuple[int, int, str]]:
    """``(start, end, prompt)`` entries that cover ``[0, frames)``, validated."""
    entries = sorted((int(a), int(b), t) for a, b, t in timeline)
    if not entries:
        raise ParameterError("timeline", "is empty")
    check_prompts([t for _, _, t in entries])
    covered = 0
    for start, end, _ in entries:
        if end <= start:
            raise ParameterError("timeline", f"{start}:{end} is reversed or empty (START:END, START before END)")
        if start > covered:
            raise ParameterError("timeline", f"entries must cover 0..{frames} without gaps; {start}:{end} "
                                 f"follows {covered}")
        if start < covered:
            raise ParameterError("timeline", f"{start}:{end} overlaps the entry before it (which ends at {covered}): "
                                 "which prompt holds there is ambiguous")
        if end > frames:
            raise ParameterError("timeline", f"{start}:{end} reaches past the clip's {frames} frames")
        covered = end
    if covered < frames:
        raise ParameterError("timeline", f"covers frames 0..{covered}, the clip has {frames}")
    return entries


def prompt_at(timeline: list[tuple[int, int, str]], frame: int) -> str:
    for start, end, text in timeline:
        if start <= frame < end:
            return text
    return timeline[-1][2]


def seams(joints: np.ndarray, starts: list[int], overlap: int) -> dict:
    """The largest frame-to-frame joint displacement (m) at the seams (where each window's own
    motion follows its held overlap) and inside the windows."""
    step = np.linalg.norm(np.diff(joints, axis=1), axis=-1).max(axis=(0, 2))  # (T-1,)
    seam_steps = [s + overlap - 1 for s in starts[1:] if 0 <= s + overlap - 1 < len(step)]
    inside = np.ones(len(step), dtype=bool)
    inside[seam_steps] = False
    return {"seam_frames": [s + 1 for s in seam_steps],
            "seam_jump_max_m": float(step[seam_steps].max()) if seam_steps else 0.0,
            "inner_jump_max_m": float(step[inside].max()) if inside.any() else 0.0}

"""The InterHuman evaluation protocol (official ``tools/eval.py``), with the physics columns of
the audit beside the text metrics (``intergen-phys eval``).

Per replication (official: 20), for the ground truth and for every generated row (the model
plain, and with each requested projection schedule):

* **Ground truth** is read from the split as the official loader does (random window of at
  most the model's training length, random person order twice, no mirroring outside
  ``train``), shuffled, in batches of ``batch_size`` (official 96) with the last partial batch
  dropped. A second pass (another crop and order) is the FID reference, as the official
  ``gt_loader`` is a separate iteration of the same data.
* **Generated** rows sample one motion per ground-truth item, with its text and length, and
  de-normalise and zero-pad it to the window (the model's own features, as the evaluator reads
  them). Rows share their noise: plain and projected differ by the projection only.
* Per batch the evaluator's co-embeddings (its length-sorted order, official) give
  R-precision (top 1/2/3) and MM-Dist (the trace of the text-motion distance matrix); all
  motion embeddings give FID against the reference pass and Diversity
  (``diversity_times`` pairs, official 300). **MModality**: ``mm_samples`` items (official 100)
  get ``mm_repeats`` generations each (official 30), ``mm_times`` pairs (official 10).
* **Physics** columns: every motion of the row through the audit (MuJoCo scene): the means of
  the penetration frame ratio, the deepest collision (``separation_depth_max_m``), Phys-Err,
  skate (PhysDiff), float and the contact frame ratio.

Each metric is the mean over replications with the 95 % interval ``1.96 std / sqrt(n)``
(official ``get_metric_statistics``). Every random draw comes from ``numpy.random.default_rng``
seeded by ``(seed, replication, purpose)``, so a seed reproduces the table exactly; each
finished replication is saved (``OUT/replications/NN.json``) and a rerun continues from them.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from intergen_phys.data.interhuman import InterHumanDataset
from intergen_phys.errors import ParameterError
from intergen_phys.evaluation import metrics as M
from intergen_phys.evaluation.interclip import EvaluatorError, InterCLIP
from intergen_phys.fileio import atomic_write_text
from intergen_phys.formats.clip import Clip
from intergen_phys.motion.layout import FEATURE_DIM
from intergen_phys.motion.representation import features_to_joints

TEXT_METRICS = ("R_precision_top1", "R_precision_top2", "R_precision_top3", "FID", "MM_Dist", "Diversity",
                "MModality")
PHYSICS_METRICS = {"penetration_frame_ratio": "penetration_frame_ratio",
                   "collision_depth_m": "separation_depth_max_m", "phys_err_mm": "phys_err_mm",
                   "skate_mm": "skate_mm", "float_mm": "float_mm", "contact_frame_ratio": "contact_frame_ratio"}


@dataclass
class EvalOptions:
    """The protocol's sizes (official defaults) and sampling settings."""

    split: str = "test"
    batch_size: int = 96
    replications: int = 20
    mm_samples: int = 100
    mm_repeats: int = 30
    mm_times: int = 10
    diversity_times: int = 300
    steps: int = 50
    solver: str = "ddim"
    guidance: float = 3.5
    projections: tuple[str, ...] = ("end4",)
    strength: str = "kinematic"
    finish: str = "rigid"  # the last projected step's rigid solve (sampling.projection.FINISHES)
    sample_batch: int = 8
    seed: int = 0
    physics: bool = True
    extra: dict = field(default_factory=dict)

    def check(self) -> None:
        for name in ("batch_size", "replications", "mm_samples", "mm_times", "diversity_times", "steps",
                     "sample_batch"):
            if getattr(self, name) < 1:
                raise ParameterError(name, f"must be >= 1, got {getattr(self, name)}")
        if self.batch_size < 3:
            raise ParameterError("batch_size", f"must be >= 3 (R-precision top 3), got {self.batch_size}")
        if self.mm_repeats <= self.mm_times:
            raise ParameterError("mm_repeats", f"must exceed --mm-times ({self.mm_times}): MModality draws "
                                               f"{self.mm_times} pairs without replacement, got {self.mm_repeats}")

    def fingerprint(self, model: str, evaluator: str, data: str) -> str:
        """What a saved replication must share with this run to be reused."""
        text = json.dumps({**asdict(self), "model": model, "evaluator": evaluator, "data": data}, sort_keys=True,
                          default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _rng(seed: int, replication: int, purpose: str) -> np.random.Generator:
    return np.random.default_rng([seed, replication, int(hashlib.sha256(purpose.encode()).hexdigest()[:8], 16)])


def check_data(dataset: InterHumanDataset, options: EvalOptions, source: str) -> int:
    """The number of motions a replication uses (whole batches), after checking the split can hold it."""
    n = len(dataset)
    if n < options.batch_size:
        raise EvaluatorError(f"the {options.split!r} split holds {n} items, fewer than one batch of "
                             f"{options.batch_size} (--batch-size; the official protocol uses 96)", source)
    used = (n // options.batch_size) * options.batch_size
    if used <= options.diversity_times:
        raise EvaluatorError(f"Diversity draws {options.diversity_times} motions without replacement from the "
                             f"{used} a replication uses: give --diversity-times below {used}", source)
    if options.mm_samples > used:
        raise EvaluatorError(f"--mm-samples {options.mm_samples} exceeds the {used} motions a replication uses",
                             source)
    return used


@dataclass
class Motions:
    """One row's motions of a replication: features (N, window, 2, 262) de-normalised, zero after
    each length; lengths (N,); texts; for generated rows the sampled clips (what the audit reads)."""

    features: np.ndarray
    lengths: np.ndarray
    texts: list[str]
    clips: list[Clip] | None = None


def ground_truth(dataset: InterHumanDataset, used: int, seed: int, replication: int, purpose: str) -> Motions:
    """A shuffled pass over the split (its own crops and person order), the first ``used`` items."""
    dataset.set_epoch(int(_rng(seed, replication, purpose + "/epoch").integers(2**31)))
    order = _rng(seed, replication, purpose).permutation(len(dataset))[:used]
    items = [dataset[int(i)] for i in order]
    return Motions(np.stack([it["motion"] for it in items]), np.array([it["length"] for it in items]),
                   [it["text"] for it in items])


def generate(sampler, reference: Motions, options: EvalOptions, projection, seed: int, progress: bool,
             desc: str) -> Motions:
    """One generated motion per item of ``reference`` (its text and length), de-normalised, padded."""
    out = np.zeros_like(reference.features)
    lengths = reference.lengths
    groups: dict[int, list[int]] = {}
    for i, length in enumerate(lengths):
        groups.setdefault(int(length), []).append(i)
    clips: dict[int, Clip] = {}
    bar = tqdm(total=len(lengths), desc=desc, unit="motion", disable=not progress, leave=False)
    for length, members in sorted(groups.items()):
        for start in range(0, len(members), options.sample_batch):
            chunk = members[start:start + options.sample_batch]
            chunk_seed = int(np.random.default_rng([seed, length, start]).integers(2**31))
            made = sampler.sample([reference.texts[i] for i in chunk], frames=length, seed=chunk_seed,
                                  steps=options.steps, guidance=options.guidance, batch_size=options.sample_batch,
                                  projection=projection, solver=options.solver)
            for i, clip in zip(chunk, made):
                out[i, :length] = clip.features.transpose(1, 0, 2)
                clips[i] = clip
            bar.update(len(chunk))
    bar.close()
    return Motions(out, lengths.copy(), list(reference.texts), [clips[i] for i in range(len(lengths))])


def embeddings(evaluator: InterCLIP, motions: Motions, batch_size: int) -> dict:
    """R-precision counts, MM-Dist sum and all motion embeddings, batch by batch (official order)."""
    top_k = np.zeros(3)
    mm_dist, sizes, activations = 0.0, 0, []
    b, t = motions.features.shape[:2]
    for start in range(0, b, batch_size):
        part = slice(start, start + batch_size)
        feats = torch.from_numpy(motions.features[part]).float()
        text_emb, motion_emb = evaluator.co_embeddings(motions.texts[part], feats[:, :, 0], feats[:, :, 1],
                                                       motions.lengths[part])
        dist = M.euclidean_distance_matrix(text_emb.numpy(), motion_emb.numpy())
        mm_dist += float(dist.trace())
        top_k += M.calculate_top_k(np.argsort(dist, axis=1), 3).sum(axis=0)
        sizes += len(text_emb)
        activations.append(motion_emb.numpy())
    return {"R_precision": top_k / sizes, "MM_Dist": mm_dist / sizes, "activations": np.concatenate(activations)}


def physics_columns(motions: Motions, progress: bool, desc: str) -> dict[str, float | None]:
    """Means over the row's motions of the audit's physics metrics (each motion within its
    length); a motion the audit refuses (not a skeleton, wrong frame) counts in ``unaudited``."""
    from intergen_phys.audit import audit_clip
    from intergen_phys.errors import IntergenPhysError

    rows, refused = [], 0
    for i in tqdm(range(len(motions.lengths)), desc=desc, unit="motion", disable=not progress, leave=False):
        if motions.clips is not None:
            clip = motions.clips[i]
        else:
            length = int(motions.lengths[i])
            clip = Clip(joints=features_to_joints(motions.features[i, :length].transpose(1, 0, 2)))
        try:
            rows.append(audit_clip(clip).metrics)
        except IntergenPhysError:
            refused += 1
    columns: dict[str, float | None] = {}
    for name, key in PHYSICS_METRICS.items():
        values = [r[key] for r in rows if r.get(key) is not None and np.isfinite(r[key])]
        columns[name] = float(np.mean(values)) if values else None
    columns["unaudited"] = float(refused)
    return columns


def multimodality(sampler, evaluator: InterCLIP, reference: Motions, options: EvalOptions, projection, seed: int,
                  rng: np.random.Generator, progress: bool, desc: str) -> float:
    """MModality: ``mm_samples`` items, ``mm_repeats`` generations of each, ``mm_times`` pairs."""
    chosen = rng.choice(len(reference.lengths), options.mm_samples, replace=False)
    acts = []
    for k, i in enumerate(tqdm(chosen, desc=desc, unit="text", disable=not progress, leave=False)):
        length = int(reference.lengths[i])
        texts = [reference.texts[i]] * options.mm_repeats
        made = sampler.sample(texts, frames=length, seed=int(np.random.default_rng([seed, k]).integers(2**31)),
                              steps=options.steps, guidance=options.guidance, batch_size=options.sample_batch,
                              projection=projection, solver=options.solver)
        feats = torch.from_numpy(np.stack([c.features.transpose(1, 0, 2) for c in made])).float()
        acts.append(evaluator.motion_embeddings(feats[:, :, 0], feats[:, :, 1], np.full(len(made), length)).numpy())
    return M.calculate_multimodality(np.stack(acts), options.mm_times, rng=rng)


def replication(sampler, evaluator: InterCLIP, dataset: InterHumanDataset, options: EvalOptions, used: int,
                r: int, progress: bool = True) -> dict[str, dict[str, float | None]]:
    """Every row's metrics for replication ``r``."""
    from intergen_phys.physics.project import ProjectionParams
    from intergen_phys.sampling.projection import Projection

    seed = options.seed
    truth = ground_truth(dataset, used, seed, r, "ground truth")
    reference_acts = embeddings(evaluator, ground_truth(dataset, used, seed, r, "fid reference"),
                                options.batch_size)["activations"]
    ref_mu, ref_cov = M.calculate_activation_statistics(reference_acts)
    rows: dict[str, tuple[Motions, object]] = {"ground truth": (truth, None)}
    noise_seed = int(_rng(seed, r, "generation").integers(2**31))
    for name in ("plain", *options.projections):
        projection = None if name == "plain" else Projection(name, ProjectionParams(strength=options.strength),
                                                             finish=options.finish)
        label = name if name == "plain" else f"projected {name}"
        rows[label] = (generate(sampler, truth, options, projection, noise_seed, progress, f"{label} r{r}"),
                       projection)
    result: dict[str, dict[str, float | None]] = {}
    for label, (motions, projection) in rows.items():
        emb = embeddings(evaluator, motions, options.batch_size)
        mu, cov = M.calculate_activation_statistics(emb["activations"])
        row = {f"R_precision_top{k + 1}": float(emb["R_precision"][k]) for k in range(3)}
        row["FID"] = M.calculate_frechet_distance(ref_mu, ref_cov, mu, cov)
        row["MM_Dist"] = float(emb["MM_Dist"])
        row["Diversity"] = M.calculate_diversity(emb["activations"], options.diversity_times,
                                                 rng=_rng(seed, r, f"diversity/{label}"))
        if label == "ground truth":
            row["MModality"] = None  # no repeated generations of the ground truth (official: not reported)
        else:
            row["MModality"] = multimodality(sampler, evaluator, truth, options, projection,
                                             int(_rng(seed, r, "mm generation").integers(2**31)),
                                             _rng(seed, r, f"mm/{label}"), progress, f"MModality {label} r{r}")
        if options.physics:
            row.update(physics_columns(motions, progress, f"physics {label} r{r}"))
        result[label] = row
    return result


def summarize(replications: list[dict]) -> dict[str, dict[str, dict]]:
    """Mean and 95 % interval of every metric of every row over the replications."""
    table: dict[str, dict[str, dict]] = {}
    for label in replications[0]:
        table[label] = {}
        for metric in replications[0][label]:
            values = [rep[label][metric] for rep in replications]
            if any(v is None for v in values):
                table[label][metric] = {"mean": None, "interval": None}
                continue
            mean, interval = M.get_metric_statistics(np.array(values), len(values))
            table[label][metric] = {"mean": float(mean), "interval": float(interval)}
    return table


def table_markdown(table: dict, options: EvalOptions, header: str) -> str:
    """The table as researchers report it: each metric ``mean ± interval``."""
    metrics = list(next(iter(table.values())))
    names = {"R_precision_top1": "R@1", "R_precision_top2": "R@2", "R_precision_top3": "R@3",
             "MM_Dist": "MM-Dist", "penetration_frame_ratio": "pen. frames", "collision_depth_m": "collision (m)",
             "phys_err_mm": "Phys-Err (mm)", "skate_mm": "skate (mm)", "float_mm": "float (mm)",
             "contact_frame_ratio": "contact frames"}
    lines = [header, "", "| row | " + " | ".join(names.get(m, m) for m in metrics) + " |",
             "|---" * (len(metrics) + 1) + "|"]
    for label, row in table.items():
        cells = []
        for m in metrics:
            v = row[m]
            cells.append("-" if v["mean"] is None else f"{v['mean']:.3f} ± {v['interval']:.3f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", f"{options.replications} replications, batches of {options.batch_size}, "
              f"{options.steps} {solver_name(options.solver)} steps, guidance {options.guidance}, "
              f"MModality {options.mm_samples} texts x "
              f"{options.mm_repeats} repeats ({options.mm_times} pairs), Diversity {options.diversity_times} pairs; "
              "± is 1.96 std / sqrt(replications)."]
    return "\n".join(lines) + "\n"


def solver_name(solver: str) -> str:
    """How a table names the solver: DDIM, DPM-Solver++(2M)."""
    return {"ddim": "DDIM", "dpm++2m": "DPM-Solver++(2M)"}.get(solver, solver)


def run_protocol(sampler, evaluator: InterCLIP, data: str | Path, out: str | Path, options: EvalOptions,
                 model_name: str, evaluator_name: str, progress: bool = True) -> dict:
    """All replications (saved as they finish, reused on a rerun with the same settings), the table."""
    options.check()
    dataset = InterHumanDataset(data, options.split, max_length=sampler.window, seed=options.seed,
                                mirror_augment=False)
    used = check_data(dataset, options, str(data))
    out = Path(out)
    fingerprint = options.fingerprint(model_name, evaluator_name, str(Path(data).resolve()))
    folder = out / "replications"
    done: list[dict] = []
    torch.manual_seed(options.seed)
    for r in tqdm(range(options.replications), desc="replications", disable=not progress):
        path = folder / f"{r:02d}.json"
        if path.is_file():
            saved = json.loads(path.read_text())
            if saved.get("fingerprint") == fingerprint:
                done.append(saved["rows"])
                continue
        rows = replication(sampler, evaluator, dataset, options, used, r, progress)
        atomic_write_text(path, json.dumps({"fingerprint": fingerprint, "replication": r, "rows": rows}, indent=1))
        done.append(rows)
    table = summarize(done)
    return {"table": table, "options": asdict(options), "motions_per_replication": used, "model": model_name,
            "evaluator": evaluator_name, "data": str(data), "fingerprint": fingerprint,
            "features_dim": FEATURE_DIM}

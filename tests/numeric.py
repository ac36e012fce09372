"""Float comparisons for the parity tests: tolerances derived from float32 arithmetic and from the
spread measured across CPU kernel paths, and one comparison that records what it measured.

Why a tolerance at all: the official reference vectors were made on one CPU. Another CPU runs other
kernels (ATen's AVX-512, AVX2 or scalar loops, MKL's and oneDNN's blocking, FMA or not), which sum
in another order; a float32 result then differs in its last bits. A tolerance measured on one CPU
("measured 1.9e-6") is a fact about that CPU; the ones here are bounds that hold on any of them,
each derived below, and still fail the bugs the tests exist for (tests/test_tolerances.py plants them).

How the errors scale: a float32 operation rounds with relative error at most ``F32_EPS / 2``. A sum
of N terms computed in another order differs by at most about ``N * F32_EPS * sum|terms|`` (worst
case) and typically ``sqrt(N) * F32_EPS * sum|terms|`` (rounding errors of random sign). A network
of L such layers compounds them, so its output differs by about ``L * sqrt(N) * F32_EPS`` relative to
the size of its activations. Every comparison below is therefore made relative to the scale of the
compared values (``max|want|``), not element by element: an element that is near zero after a
cancellation carries the absolute error of the large terms it came from.

``scripts/kernel_spread.py`` runs the parity tests under every kernel path this CPU can force
(``ATEN_CPU_CAPABILITY``, ``MKL_ENABLE_INSTRUCTIONS``, ``ONEDNN_MAX_CPU_ISA``, 1 or 2 threads) with
``INTERGEN_PHYS_SPREAD_LOG`` set, and prints the largest difference each comparison saw beside its
tolerance: that table is where the README's "within X on every kernel path tried" comes from.
"""

from __future__ import annotations

import json
import os

import numpy as np

#: float32 machine epsilon (2**-23): the spacing of float32 numbers at 1.
F32_EPS = float(np.finfo(np.float32).eps)
#: float64 machine epsilon (2**-52).
F64_EPS = float(np.finfo(np.float64).eps)

# ---------------------------------------------------------------------------------------------
# The tolerances, relative to max|want| of the compared array (or |want| of a scalar).
# ---------------------------------------------------------------------------------------------

#: process_motion_np and the two-person alignment (float32): a 3x3 einsum (3-term sums), a
#: quaternion from two hip vectors (a norm: a 3-term sum and a sqrt), rotation by it (qrot: two
#: cross products), a floor and an origin subtracted: about 10 rounded operations deep on values of
#: order 1 m. Worst case 10 * F32_EPS = 1.2e-6 relative to the largest coordinate (several metres),
#: which with a margin of 4 is 5e-6 (the reference README: "up to a few 1e-6 absolute"; seed 1 of the
#: official generator measured 2.4e-6 on an AVX2 CPU; these reference vectors reproduce bit for bit
#: on every path tried here). A sign flip of the velocities moves them by twice their size, 0.16 of
#: the position scale: caught.
REPRESENTATION_REL = 40 * F32_EPS  # 4.8e-6

#: The denoiser (official test config: latent 64, ff 128, 2 layers): per layer about 6 matmuls or
#: reductions of N <= 262 terms, so sqrt(N) * F32_EPS ~ 2e-6 worst per dot product, 12 of them deep,
#: typically much less because rounding errors cancel. Measured across kernel paths
#: (scripts/kernel_spread.py): at most 3.6e-7 relative. The bound must stay below what a LayerNorm
#: eps of 1e-5 (torch's default) instead of the official 1e-6 changes, about 4.5e-6 / var of the
#: normalised activations, measured 1.6e-6 relative on the reference inputs. 1e-6 is 2.8x the
#: spread measured and 1.6x below the planted bug: the two are only 4.5x apart, so this is the one
#: tolerance that cannot be loose (CI's kernel-path run is what would show a CPU where it fails).
DENOISER_REL = 1e-6

#: DDIM over 50 steps with classifier-free guidance: each step is x_{t-1} = a x0 + b x_t with |a|,|b|
#: <= ~1 plus the network's error, so errors add over K = 50 steps (they do not compound: the update
#: contracts). 50 steps * the denoiser's spread (3.6e-7) * guidance 3.5 (the guided mix amplifies
#: the cond/uncond difference) is about 6e-5 relative at worst; measured at most 1.6e-6 (scalar
#: path). The LayerNorm eps bug moves the final sample by 6.9e-6 relative: 4e-6 is 2.6x the
#: measured spread and 1.7x below the bug.
DDIM_REL = 4e-6

#: The loss scalars (means over 2 x 40 x 2 x 262 values, terms of a float32 network-free pipeline of
#: forward kinematics, velocities and distances): a mean of N = 42k terms in another summation order
#: differs by sqrt(N) * F32_EPS ~ 2.5e-5 relative at worst, typically far less (pairwise summation:
#: log2(N) * F32_EPS = 1.8e-6). The reference README suggests rtol 1e-5: taken. A loss mask from the
#: wrong batch item changes the per-person terms and simple by 3.9e-3 to 1.0 relative: caught
#: (tests/test_tolerances.py).
LOSS_REL = 1e-5

#: RO (relative orientation) is the mean of squared differences of two persons' float32 facing
#: quaternions that nearly agree: a difference of values of order 1 whose result is ~1e-2, so the
#: rounding error of the inputs (F32_EPS) appears relative to 1e-2: 1e-7 / 1e-2 = 1e-5 per element,
#: and the reference README says rtol 1e-4 (measured 6.6e-6 on an AVX2 CPU, 1.8e-5 on the official
#: generator's seed 1).
RO_REL = 1e-4

#: The training path: the denoiser on x_t = q_sample(target, noise, t) (inputs of order 10), its
#: output compared at the denoiser's tolerance, the losses on that output at 2e-5: the network's
#: relative error (DENOISER_REL) propagates into the squared-error means (factor 2 for a square),
#: and a mean over 42k terms adds LOSS_REL: 2 * 1e-6 + 1e-5 ~ 1.2e-5, with a margin 2e-5.
TRAINING_LOSS_REL = 2e-5

#: Two terms of the training path are small results of large inputs, so the network's error weighs
#: more in them. FC is w * mean |v|^2 over the frames in foot contact, where the feet move slowly:
#: |v| ~ sqrt(FC / w) = sqrt(3e-4 / 30) = 3 mm/frame, while v is the difference of positions of
#: order 1 m that carry the network's error (DENOISER_REL * max|output| * max std = 1e-6 * 11.8 *
#: 0.77 = 9e-6 m): a square's relative error 2 * 2 * 9e-6 / 3e-3 = 1.2e-2 at worst on one frame,
#: averaged over ~100 contact frames with random signs, 1.2e-3. RO is RO_REL's near-cancellation
#: with the network's error on top. Measured across kernel paths at most 4.5e-5 (RO) and 3.1e-5
#: (FC): 3e-4 is the derived typical bound and 6x the spread measured.
TRAINING_SMALL_TERM_REL = 3e-4

#: InterCLIP embeddings (the reference config: latent 64, ff 128, 2 layers per tower, input 258):
#: like the denoiser, L * sqrt(N) * F32_EPS = 4 * 16 * 1.2e-7 = 7.7e-6 relative to the embedding
#: scale at worst; the reference README asks 1e-5 absolute (the embeddings are of order 1). 1e-5
#: relative; measured at most 6.3e-7 (16x margin).
EVALUATOR_REL = 1e-5

#: Distance matrices and activation statistics (float32 sums over D = 512): sqrt(512) * F32_EPS =
#: 2.7e-6, the README suggests 1e-5 relative. FID (a float64 sqrtm of a rank-deficient product,
#: N 300 < D 512) has 1e-5 in the README too. Measured at most 1.1e-7 (dist_mat).
METRICS_REL = 1e-5

#: float64 schedule maths: a cumulative product of 1000 factors, each with one rounding: 1000 *
#: F64_EPS = 2.2e-13 relative worst case (numpy's SIMD transcendental functions may differ by a few
#: ulp between CPUs, which this covers).
SCHEDULE_REL = 1000 * F64_EPS


def max_difference(got, want, scale: float | None = None) -> tuple[float, float]:
    """``(max|got - want|, that divided by scale)`` over all elements (float64 arithmetic);
    ``scale`` defaults to ``max|want|``."""
    got = np.asarray(got, dtype=np.float64)
    want = np.asarray(want, dtype=np.float64)
    if got.shape != want.shape:
        raise AssertionError(f"shape {got.shape} != {want.shape}")
    diff = float(np.max(np.abs(got - want))) if got.size else 0.0
    if scale is None:
        scale = float(np.max(np.abs(want))) if want.size else 0.0
    return diff, (diff / scale if scale > 0 else (0.0 if diff == 0 else float("inf")))


def assert_close(name: str, got, want, rel: float, scale: float | None = None) -> float:
    """Assert that ``got`` is within ``rel * scale`` of ``want`` (``scale`` defaults to ``max|want|``;
    give the size of the values a result was computed from where it is a difference of larger ones).

    Returns the relative difference. With ``INTERGEN_PHYS_SPREAD_LOG`` set, appends one JSON line
    ``{"name", "abs", "rel", "tolerance"}`` to that file (``scripts/kernel_spread.py`` reads it).
    """
    diff, relative = max_difference(got, want, scale)
    log = os.environ.get("INTERGEN_PHYS_SPREAD_LOG")
    if log:
        with open(log, "a") as handle:
            handle.write(json.dumps({"name": name, "abs": diff, "rel": relative, "tolerance": rel}) + "\n")
    assert relative <= rel, f"{name}: max |diff| {diff:.3g} is {relative:.3g} of max|want|, above {rel:.3g}"
    return relative


def exceeds(got, want, rel: float, scale: float | None = None) -> bool:
    """Whether ``got`` differs from ``want`` by more than ``rel * scale`` (a planted bug shows)."""
    return max_difference(got, want, scale)[1] > rel

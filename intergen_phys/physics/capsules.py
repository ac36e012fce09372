"""Capsule geometry in torch: endpoints from MuJoCo geom poses, and capsule-capsule distance.

A capsule is a segment ``p -> q`` swept by a radius (a sphere is a capsule with ``p = q``).
The distance is differentiable (clamped closest points, after Ericson, *Real-Time Collision
Detection* 5.1.9), so the same function measures the persons' separation in the audit and
drives the projection's optimiser.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

_EPS = 1e-12


def segment_closest(p1: torch.Tensor, q1: torch.Tensor, p2: torch.Tensor, q2: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """Closest points of segments ``p1q1`` and ``p2q2`` (broadcast ``(..., 3)``)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = (d1 * d1).sum(-1), (d2 * d2).sum(-1)
    b, c, f = (d1 * d2).sum(-1), (d1 * r).sum(-1), (d2 * r).sum(-1)
    denom = a * e - b * b
    s = ((b * f - c * e) / denom.clamp_min(_EPS)).clamp(0, 1)
    t = (b * s + f) / e.clamp_min(_EPS)
    s = torch.where(t < 0, (-c / a.clamp_min(_EPS)).clamp(0, 1),
                    torch.where(t > 1, ((b - c) / a.clamp_min(_EPS)).clamp(0, 1), s))
    t = t.clamp(0, 1)
    return p1 + d1 * s[..., None], p2 + d2 * t[..., None]


def capsule_distance(p1, q1, r1, p2, q2, r2) -> torch.Tensor:
    """Signed surface distance (m) between capsules; negative = penetration depth."""
    c1, c2 = segment_closest(p1, q1, p2, q2)
    return (c1 - c2).norm(dim=-1) - r1 - r2


def geom_capsules(model: mujoco.MjModel, geom_xpos: np.ndarray, geom_xmat: np.ndarray, geoms: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Endpoints ``(T, G, 3)`` x2 and radii ``(G,)`` of capsule/sphere ``geoms`` from their poses.

    A MuJoCo capsule's axis is its local z, half-length ``size[1]``; a sphere has length 0.
    """
    half = np.where(model.geom_type[geoms] == mujoco.mjtGeom.mjGEOM_CAPSULE, model.geom_size[geoms, 1], 0.0)
    axis = geom_xmat[:, geoms][..., 2] * half[None, :, None]
    centre = geom_xpos[:, geoms]
    return centre - axis, centre + axis, model.geom_size[geoms, 0].copy()


def min_pair_distance(a: tuple, b: tuple, candidates: int = 16, tolerance: float = 0.005,
                      relative: float = 0.05) -> np.ndarray:
    """Per-frame minimum distance (m) between two sets of capsules ``(p (T,G,3), q, r (G,))``.

    Without evaluating every pair: a pair's distance is at least the gap between the
    capsules' axis-aligned boxes. The ``candidates`` pairs with the smallest bounds are
    measured exactly; the true minimum lies between the next bound and the best of them, so
    frames where that interval is wider than ``tolerance`` (m) or ``relative`` times the
    distance are measured against every pair. The result is within that tolerance of the
    exact minimum: 5 mm for persons up to 10 cm apart, 5 % beyond.
    """
    (pa, qa, ra), (pb, qb, rb) = (tuple(np.asarray(x, dtype=np.float32) for x in c) for c in (a, b))
    # Axis-aligned boxes around each capsule; the gap between two boxes bounds their distance
    # from below (boxes that overlap bound nothing: those pairs rank first as candidates).
    lo_a, hi_a = np.minimum(pa, qa) - ra[:, None], np.maximum(pa, qa) + ra[:, None]
    lo_b, hi_b = np.minimum(pb, qb) - rb[:, None], np.maximum(pb, qb) + rb[:, None]
    gap = np.maximum(np.maximum(lo_b[:, None] - hi_a[:, :, None], lo_a[:, :, None] - hi_b[:, None]), 0.0)
    box = np.sqrt((gap * gap).sum(-1))
    bound = np.where(box > 0, box, -np.inf).reshape(pa.shape[0], -1)  # (T, Ga*Gb)

    k = min(candidates, bound.shape[1] - 1)
    order = np.argpartition(bound, k, axis=1)
    pick = order[:, :k]
    ia, ib = np.divmod(pick, pb.shape[1])
    rows = np.arange(pa.shape[0])[:, None]
    t = lambda x: torch.as_tensor(x, dtype=torch.float32)  # noqa: E731  (mm precision is plenty)
    exact = capsule_distance(t(pa[rows, ia]), t(qa[rows, ia]), t(ra[ia]), t(pb[rows, ib]), t(qb[rows, ib]),
                             t(rb[ib])).numpy().min(axis=1)
    next_bound = bound[rows[:, 0], order[:, k]]
    unsure = np.flatnonzero(exact - next_bound > np.maximum(tolerance, relative * np.abs(exact)))
    if unsure.size:  # rare: measure those frames against every pair
        full = capsule_distance(t(pa[unsure][:, :, None]), t(qa[unsure][:, :, None]), t(ra[None, :, None]),
                                t(pb[unsure][:, None]), t(qb[unsure][:, None]), t(rb[None, None]))
        exact[unsure] = full.flatten(1).min(1).values.numpy()
    return exact

"""Capsule geometry in numpy: endpoints from MuJoCo geom poses, and capsule-capsule distance.

A capsule is a segment ``p -> q`` swept by a radius (a sphere is a capsule with ``p = q``).
The distance uses the clamped closest points of the two segments (Ericson, *Real-Time
Collision Detection* 5.1.9), vectorised over any leading axes. Why not ``mujoco.mj_geomDistance``:
it is one pair per call, and the audit measures frames x 26 x 26 pairs at once.
"""

from __future__ import annotations

import mujoco
import numpy as np

_EPS = 1e-12


def dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Dot products over the last axis (broadcast ``(..., 3)``). ``einsum`` rather than
    ``(u * v).sum(-1)``: no temporary product array and no reduction over an axis of 3, which
    made the sums most of the audit's capsule distances (1.5-1.7x faster on their shapes)."""
    return np.einsum("...i,...i->...", u, v)


def segment_closest(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of segments ``p1q1`` and ``p2q2`` (broadcast ``(..., 3)``)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = dot(d1, d1), dot(d2, d2)
    b, c, f = dot(d1, d2), dot(d1, r), dot(d2, r)
    denom = a * e - b * b
    s = np.clip((b * f - c * e) / np.maximum(denom, _EPS), 0, 1)
    t = (b * s + f) / np.maximum(e, _EPS)
    s = np.where(t < 0, np.clip(-c / np.maximum(a, _EPS), 0, 1),
                 np.where(t > 1, np.clip((b - c) / np.maximum(a, _EPS), 0, 1), s))
    t = np.clip(t, 0, 1)
    return p1 + d1 * s[..., None], p2 + d2 * t[..., None]


def capsule_distance(p1, q1, r1, p2, q2, r2) -> np.ndarray:
    """Signed surface distance (m) between capsules; negative = penetration depth."""
    c1, c2 = segment_closest(p1, q1, p2, q2)
    gap = c1 - c2
    return np.sqrt(dot(gap, gap)) - r1 - r2


def point_capsule_distance(x: np.ndarray, p: np.ndarray, q: np.ndarray, r) -> np.ndarray:
    """Signed surface distance (m) from points ``x`` to capsules ``p -> q`` of radius ``r``
    (broadcast ``(..., 3)``): :func:`capsule_distance` with a segment of length 0, without its
    general segment-segment case (a third of the work)."""
    d = q - p
    t = np.clip(dot(x - p, d) / np.maximum(dot(d, d), _EPS), 0, 1)
    gap = p + d * t[..., None] - x
    return np.sqrt(dot(gap, gap)) - r


def geom_capsules(model: mujoco.MjModel, geom_xpos: np.ndarray, geom_xmat: np.ndarray, geoms: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Endpoints ``(T, G, 3)`` x2 and radii ``(G,)`` of capsule/sphere ``geoms`` from their poses.

    A MuJoCo capsule's axis is its local z, half-length ``size[1]``; a sphere has length 0.
    """
    half = np.where(model.geom_type[geoms] == mujoco.mjtGeom.mjGEOM_CAPSULE, model.geom_size[geoms, 1], 0.0)
    axis = geom_xmat[..., 2][:, geoms] * half[None, :, None]  # the z columns alone, not the whole matrices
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
    exact = capsule_distance(pa[rows, ia], qa[rows, ia], ra[ia], pb[rows, ib], qb[rows, ib], rb[ib]).min(axis=1)
    next_bound = bound[rows[:, 0], order[:, k]]
    unsure = np.flatnonzero(exact - next_bound > np.maximum(tolerance, relative * np.abs(exact)))
    if unsure.size:  # rare: measure those frames against every pair
        full = capsule_distance(pa[unsure][:, :, None], qa[unsure][:, :, None], ra[None, :, None],
                                pb[unsure][:, None], qb[unsure][:, None], rb[None, None])
        exact[unsure] = full.reshape(len(unsure), -1).min(axis=1)
    return exact


def separation_along(a: tuple, b: tuple, direction: np.ndarray, max_shift: float = 1.0,
                     precision: float = 2e-6) -> np.ndarray:
    """Smallest shift ``s >= 0`` (m) of capsules ``b`` along ``direction`` that leaves them apart
    from capsules ``a``, per pair ``(N,)``.

    ``a``, ``b`` are ``(p (N, 3), q (N, 3), r (N,))`` and ``direction`` ``(N, 3)`` unit vectors.
    Unlike the penetration depth of two capsules (the radii minus the axes' distance, which
    can never exceed the sum of the radii and falls again once thin limbs pass through each
    other), this measures how far one person must move for a pair to come apart, so it grows
    with the overlap however deep it is.

    Exact by bisection to ``precision`` (m): capsules are convex, so the shifts at which two of
    them overlap are the line ``s * direction`` through their (convex) Minkowski difference, one
    interval; a pair that overlaps at 0 separates for every shift past that interval's end, and
    apart-or-not is monotone in ``s`` on ``[0, max_shift]``. (A first version scanned 1 cm steps
    before bisecting: 113 distance evaluations per pair against 19.) Pairs apart at 0 get 0;
    pairs still overlapping at ``max_shift`` get ``max_shift``.
    """
    (pa, qa, ra), (pb, qb, rb) = a, b
    direction = np.asarray(direction, dtype=float)

    def apart(shift: np.ndarray) -> np.ndarray:
        offset = shift[:, None] * direction
        return capsule_distance(pa, qa, ra, pb + offset, qb + offset, rb) >= 0

    count = len(direction)
    lo, hi = np.zeros(count), np.full(count, float(max_shift))
    touching = ~apart(lo)
    # The separation lies in (lo, hi]; a pair never apart keeps hi = max_shift.
    for _ in range(max(int(np.ceil(np.log2(max_shift / precision))), 1)):
        mid = (lo + hi) / 2
        ok = apart(mid)
        hi, lo = np.where(ok, mid, hi), np.where(ok, lo, mid)
    return np.where(touching, hi, 0.0)

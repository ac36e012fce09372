"""What the report page needs of one audited clip, packed small (``view/NAME.json`` beside a report).

Everything comes from the audit's own measurement (:class:`~intergen_phys.physics.metrics.ClipMetrics`):
the capsules MuJoCo placed, the contacts the audit judged, its per-frame traces and the frames
behind each flag. Nothing is measured again here.

Units and frames: positions in millimetres in MuJoCo's Z-up world (the page turns them Y-up),
speeds in mm/s, depths in mm. Arrays are rounded to integers, differenced along time, split into
byte planes and deflated (:func:`pack`): a 300-frame two-person clip's 44 capsules take about 25 kB.
"""

from __future__ import annotations

import base64
import zlib

import numpy as np

from intergen_phys.formats.clip import Clip
from intergen_phys.physics import ground
from intergen_phys.physics.capsules import geom_capsules, segment_closest
from intergen_phys.physics.metrics import ARTIFACTS, ClipMetrics, MetricParams, stance_weighted
from intergen_phys.physics.scene import FOOT_SEGMENTS

#: Page format version (the page refuses payloads of another).
VERSION = 1


def pack(values: np.ndarray) -> dict:
    """An integer array as ``{"shape", "data"}``: int32, differenced along axis 0 (the first row
    as it is), its four byte planes one after another (little-endian), zlib-deflated and base64.
    The page undoes it with ``DecompressionStream("deflate")`` and two running sums."""
    values = np.asarray(values)
    if values.size and np.abs(values).max() > 2**31 - 1:
        raise ValueError("value out of int32 range")
    ints = np.ascontiguousarray(np.rint(values).astype("<i4"))
    if ints.ndim and ints.shape[0] > 1:
        ints = np.concatenate([ints[:1], np.diff(ints, axis=0)], axis=0)
    planes = ints.reshape(-1).view(np.uint8).reshape(-1, 4).T.copy()
    # zlib level 6: level 9 made a 300-frame clip's payload 11 % smaller in 5x the time (30 ms, a third of
    # the clip's whole audit)
    return {"shape": list(values.shape), "data": base64.b64encode(zlib.compress(planes.tobytes(), 6)).decode("ascii")}


def unpack(packed: dict) -> np.ndarray:
    """The inverse of :func:`pack` (tests, and Python readers of the payload)."""
    raw = np.frombuffer(zlib.decompress(base64.b64decode(packed["data"])), dtype=np.uint8)
    ints = raw.reshape(4, -1).T.copy().view("<i4").reshape(packed["shape"])
    return np.cumsum(ints, axis=0, dtype=np.int64) if ints.ndim and ints.shape[0] > 1 else ints.astype(np.int64)


def _mm(values: np.ndarray, limit: float = 1e6) -> np.ndarray:
    """Metres to whole millimetres, non-finite values and values beyond ``limit`` m clipped (a
    diverged clip's 1,000 km must not break the page)."""
    return np.rint(np.clip(np.nan_to_num(values, nan=0.0, posinf=limit, neginf=-limit), -limit, limit) * 1000)


def _spans(mask: np.ndarray) -> list[list[int]]:
    """``[first, last]`` frames of each run of True."""
    return [[int(a), int(b) - 1] for a, b in ground.runs(np.asarray(mask, dtype=bool))]


def _worst_foot_stances(stances: list[dict]) -> list[dict]:
    """The stances of the foot whose stance-length-weighted relative slip is largest (the flag is
    judged on that mean, so it can stand while no single stance passes the threshold)."""
    weighted = stance_weighted(stances, "relative")
    if not weighted:
        return []
    worst = max(weighted, key=weighted.get)
    return [st for st in stances if (st["person"], st["foot"]) == worst]


def flagged_frames(result: ClipMetrics, params: MetricParams) -> dict[str, list[list[int]]]:
    """Per flag the clip carries, the frame spans behind it; a flag judged on the clip as a
    whole (bone drift, jitter) spans every frame, a gait's its travelling frames."""
    pf, m = result.per_frame, result.metrics
    frames = m["frames"]
    thresholds = params.thresholds
    everything = np.ones(frames, dtype=bool)
    out: dict[str, list[list[int]]] = {}
    for flag in result.flags:
        if flag == "penetration":
            mask = pf["penetration_depth_m"] > params.penetration_tolerance_m
        elif flag == "ground_penetration":
            mask = (pf["lowest_point_m"] < -params.float_tolerance_m).any(axis=0)
        elif flag == "float":
            mask = pf["unsupported"].any(axis=0)
        elif flag == "hover":
            mask = (pf["lowest_point_m"] * 1000 > thresholds.get(ARTIFACTS["hover"], np.inf)).any(axis=0)
        elif flag == "teleport":
            mask = np.zeros(frames, dtype=bool)
            over = (pf["pelvis_accel_mps2"] > thresholds.get(ARTIFACTS["teleport"], np.inf)).any(axis=0)
            mask[1:1 + over.size] = over  # the acceleration at frame t + 1 (central difference)
        elif flag == "skate":
            mask = np.zeros(frames, dtype=bool)
            limit = thresholds.get(ARTIFACTS["skate"], np.inf)
            stances = [st for st in pf["stances"] if st["relative"] > limit] or _worst_foot_stances(pf["stances"])
            for stance in stances:
                mask[stance["start"]:stance["start"] + stance["frames"]] = True
        elif flag == "slide":
            mask = np.zeros(frames, dtype=bool)
            limit = thresholds.get(ARTIFACTS["slide"], -np.inf)
            drift = ground.quiet_drift(pf["stances"], m["fps"], params.ground)
            sliding = {foot for foot, speed in drift.items() if speed > limit} or set(drift)
            for stance in pf["stances"]:
                if (stance["person"], stance["foot"]) in sliding and \
                        stance["passing_mps"] < params.ground.quiet_passing_mps:
                    mask[stance["start"]:stance["start"] + stance["frames"]] = True
        elif flag == "glide":
            mask = np.asarray(pf["travelling"]).any(axis=0)
        else:
            mask = everything
        out[flag] = _spans(mask if mask.any() else everything)
    return out


def _contact_points(result: ClipMetrics, p: np.ndarray, q: np.ndarray, radius: np.ndarray, geoms: np.ndarray,
                    params: MetricParams) -> list[list[int]]:
    """Every person-person contact the audit judged within the contact distance:
    ``[frame, x, y, z, depth, geom a, geom b]`` (mm; depth > 0 inside; geoms as page indices),
    at the middle of the two surfaces' closest points."""
    contacts = result.contacts
    if contacts is None or not contacts.frame.size:
        return []
    close = contacts.distance < params.contact_distance_m
    t, pair, dist = contacts.frame[close], contacts.geoms[close], contacts.distance[close]
    index = np.full(int(geoms.max()) + 1, -1)
    index[geoms] = np.arange(len(geoms))
    a, b = index[pair[:, 0]], index[pair[:, 1]]
    ca, cb = segment_closest(p[t, a], q[t, a], p[t, b], q[t, b])
    gap = cb - ca
    unit = gap / np.maximum(np.linalg.norm(gap, axis=-1, keepdims=True), 1e-9)
    point = 0.5 * ((ca + unit * radius[a, None]) + (cb - unit * radius[b, None]))
    rows = np.column_stack([t, _mm(point), _mm(-dist), a, b]).astype(np.int64)
    return rows.tolist()


def clip_payload(name: str, clip: Clip, result: ClipMetrics, params: MetricParams | None = None) -> dict:
    """The page's data of one clip (JSON-serialisable)."""
    params = MetricParams() if params is None else params
    scene, poses, pf = result.scene, result.poses, result.per_frame
    if scene is None or poses is None:
        raise ValueError("the metrics carry no scene: measure() keeps it")
    geoms = np.flatnonzero(scene.geom_person >= 0)
    p, q, radius = geom_capsules(scene.model, poses.geom_xpos, poses.geom_xmat, geoms)
    persons, frames = scene.persons, poses.geom_xpos.shape[0]
    feet = [set(scene.geom_ids(k, FOOT_SEGMENTS)) for k in range(persons)]
    hands = set(scene.hand_geoms.tolist())
    role = ["foot" if any(int(g) in f for f in feet) else "hand" if int(g) in hands else "body" for g in geoms]
    slip = pf["sole_slip_m"]  # (P, T-1, 2) m per frame, as the audit measured it
    speed = np.concatenate([slip, slip[:, -1:]], axis=1) * clip.fps if frames > 1 else np.zeros((persons, frames, 2))
    foot_speed = np.where(pf["bearing"], speed, np.nan)
    fits = []
    for k, person_flights in enumerate(pf["flights"]):
        for flight in person_flights:
            first, fitted, residual = ground.flight_fit(pf["com_height_m"][k], flight["start"],
                                                        flight["start"] + flight["frames"], clip.fps)
            if fitted.size:
                fits.append({"person": k, "start": int(first), "mm": _mm(fitted).astype(int).tolist(),
                             "residual_mm": round(residual * 1000, 1), "explained": flight["explained"]})
    meta = clip.meta
    return {
        "version": VERSION, "name": name, "fps": float(clip.fps), "frames": int(frames), "persons": int(persons),
        "text": clip.text or "", "kind": clip.kind, "seed": meta.get("seed"),
        "strength": meta.get("projection", {}).get("strength") if "projection" in meta else None,
        "geoms": {"names": [scene.geom_names[g] for g in geoms], "person": scene.geom_person[geoms].tolist(),
                  "radius_mm": np.round(radius * 1000, 1).tolist(), "role": role},
        "ends": pack(_mm(np.stack([p, q], axis=2))),  # (T, G, 2, 3) capsule axis ends
        "contacts": _contact_points(result, p, q, radius, geoms, params),
        "bearing": pack(pf["bearing"].transpose(1, 0, 2).astype(np.int8)),  # (T, P, 2)
        "traces": {
            "penetration_mm": pack(_mm(pf["penetration_depth_m"])),
            "lowest_mm": pack(_mm(pf["lowest_point_m"]).T),  # (T, P)
            # (T, P, 2); -1 where the foot bears no weight
            "foot_speed_mms": pack(np.where(np.isnan(foot_speed), -1, _mm(foot_speed)).transpose(1, 0, 2)),
            "com_mm": pack(_mm(pf["com_height_m"]).T),  # (T, P)
        },
        "flights": fits,
        "marks": flagged_frames(result, params),
    }

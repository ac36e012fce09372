"""BVH rigs -> SMPL-22: which source joint (or point between two) is each SMPL joint, in which units.

A rig is recognised from its joint names (the built-in rigs below) or given as a JSON map. Each
SMPL joint takes the position of one source joint, of a joint's End Site (``"name/end"``), or a
point on the segment between two (``[a, b, f]`` = a + f (b - a)) where the source has no joint
where SMPL has one. Positions come from the file's own forward kinematics (offsets and channel
order per joint, position channels on any joint that has them: :mod:`intergen_phys.formats.bvh`),
so a rig is only its names and its units.

Built in (recognised from the names; ``formats/cmu.py`` says why the virtual joints sit where they
do):

========== ================= ================== ============================ =========================
SMPL       cmu31             cmu_reexport       daz                          bandai
========== ================= ================== ============================ =========================
pelvis     Hips              Hips               thighs' mid + 0.4 (abdomen)  thighs' mid + 0.5 (Spine)
L_hip      LeftUpLeg         LeftHip            lThigh                       UpperLeg_L
L_knee     LeftLeg           LeftKnee           lShin                        LowerLeg_L
L_ankle    LeftFoot          LeftAnkle          lFoot                        Foot_L
L_foot     LeftToeBase       LeftToe            lFoot End Site               Toes_L
spine1     Spine             Chest              abdomen                      Spine
spine2     Spine1            Chest2             chest                        Chest
spine3     Spine1-Neck1 0.5  Chest2-Neck 0.5    chest-neck 0.25              Chest-Neck 0.3
neck       Neck1             Neck               neck                         Neck
head       Head              Head               head                         Head
L_collar   LeftShoulder 0.4  LeftCollar 0.4     lCollar                      Shoulder_L
L_shoulder LeftArm           LeftShoulder       lShldr                       UpperArm_L
L_elbow    LeftForeArm       LeftElbow          lForeArm                     LowerArm_L
L_wrist    LeftHand          LeftWrist          lHand                        Hand_L
========== ================= ================== ============================ =========================

(right side alike; ``asf31`` is cmu31 under the ASF names ``hip, lfemur, ltibia, ...``).
``cmu_reexport`` is the CMU re-export of 22_16/23_16 (joint names one bone down the chain from
cmu31's: its ``LeftHip`` is the hip joint, its ``LeftToe`` the toe base). ``bandai`` is the Bandai
Namco Research rig (centimetres, bones along local X, a static ``joint_Root`` above ``Hips``); its
``Hips`` sits 2 cm above the hip joints where SMPL's pelvis is ~9 cm above them, hence the virtual
pelvis. The fractions follow SMPL's rest proportions.

A user's rig: a JSON file ``{"name": "...", "units": "cm", "joints": {"pelvis": "Hips", "L_hip":
"LeftUpLeg", ..., "spine3": ["Chest", "Neck", 0.5]}}`` naming every one of the 22 SMPL joints
(``motion.skeleton.JOINT_NAMES``); ``units`` is ``m``, ``cm``, ``mm``, ``inch``, ``asf`` (CMU's ASF
length unit, 0.0254 / 0.45 m) or a number of metres per file unit, and may be left out: then
``--units`` decides, or the units are recognised from the legs' length.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from intergen_phys.errors import FormatError
from intergen_phys.formats.bvh import Bvh
from intergen_phys.motion.skeleton import JOINT_NAMES

#: Metres per file unit of the units a rig or ``--units`` may name.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "asf": 0.0254 / 0.45}

#: A point: a joint name, "name/end" for its End Site, or (a, b, f) = a + f (b - a).
Point = str | tuple[str, str, float]


@dataclass(frozen=True)
class Rig:
    """A source skeleton's map to SMPL-22: ``points[k]`` places SMPL joint ``k``; ``midpoints``
    defines helper points (name -> the two joints averaged); ``unit_to_m`` is ``None`` when the
    rig does not fix its units; ``tpose`` when its files start with an added rest pose (CMU)."""

    name: str
    unit_to_m: float | None
    points: dict[int, Point]
    midpoints: dict[str, tuple[str, str]] = field(default_factory=dict)
    tpose: bool = False

    def names(self) -> set[str]:
        """The source joints the map reads."""
        out: set[str] = set()
        for point in self.points.values():
            for ref in ([point] if isinstance(point, str) else point[:2]):
                name = ref.split("/")[0]
                out |= set(self.midpoints[name]) if name in self.midpoints else {name}
        return out


def _sided(left: dict[int, Point], rename) -> dict[int, Point]:
    """``left`` plus the right side: SMPL's mirror joint of each, its names through ``rename``."""
    mirror = {1: 2, 4: 5, 7: 8, 10: 11, 13: 14, 16: 17, 18: 19, 20: 21}

    def right(point: Point) -> Point:
        return rename(point) if isinstance(point, str) else (rename(point[0]), rename(point[1]), point[2])

    return {**left, **{mirror[k]: right(v) for k, v in left.items()}}


def _left_right(n: str) -> str:
    return n.replace("Left", "Right")


CMU31 = Rig("cmu31", UNITS["asf"], {
    0: "Hips", 3: "Spine", 6: "Spine1", 9: ("Spine1", "Neck1", 0.5), 12: "Neck1", 15: "Head",
    **_sided({1: "LeftUpLeg", 4: "LeftLeg", 7: "LeftFoot", 10: "LeftToeBase", 13: ("LeftShoulder", "LeftArm", 0.4),
              16: "LeftArm", 18: "LeftForeArm", 20: "LeftHand"}, _left_right),
}, tpose=True)
ASF31 = Rig("asf31", UNITS["asf"], {
    0: "hip", 3: "upperback", 6: "thorax", 9: ("thorax", "upperneck", 0.5), 12: "upperneck", 15: "head",
    **_sided({1: "lfemur", 4: "ltibia", 7: "lfoot", 10: "ltoes", 13: ("lclavicle", "lhumerus", 0.4), 16: "lhumerus",
              18: "lradius", 20: "lwrist"}, lambda n: "r" + n[1:]),
}, tpose=True)
CMU_REEXPORT = Rig("cmu_reexport", UNITS["asf"], {
    0: "Hips", 3: "Chest", 6: "Chest2", 9: ("Chest2", "Neck", 0.5), 12: "Neck", 15: "Head",
    **_sided({1: "LeftHip", 4: "LeftKnee", 7: "LeftAnkle", 10: "LeftToe", 13: ("LeftCollar", "LeftShoulder", 0.4),
              16: "LeftShoulder", 18: "LeftElbow", 20: "LeftWrist"}, _left_right),
}, tpose=True)
DAZ = Rig("daz", UNITS["cm"], {
    0: ("thighs_mid", "abdomen", 0.4), 3: "abdomen", 6: "chest", 9: ("chest", "neck", 0.25), 12: "neck", 15: "head",
    **_sided({1: "lThigh", 4: "lShin", 7: "lFoot", 10: "lFoot/end", 13: "lCollar", 16: "lShldr", 18: "lForeArm",
              20: "lHand"}, lambda n: "r" + n[1:]),
}, midpoints={"thighs_mid": ("lThigh", "rThigh")}, tpose=True)
BANDAI = Rig("bandai", UNITS["cm"], {
    0: ("thighs_mid", "Spine", 0.5), 3: "Spine", 6: "Chest", 9: ("Chest", "Neck", 0.3), 12: "Neck", 15: "Head",
    **_sided({1: "UpperLeg_L", 4: "LowerLeg_L", 7: "Foot_L", 10: "Toes_L", 13: "Shoulder_L", 16: "UpperArm_L",
              18: "LowerArm_L", 20: "Hand_L"}, lambda n: n.replace("_L", "_R")),
}, midpoints={"thighs_mid": ("UpperLeg_L", "UpperLeg_R")})

#: The rigs recognised from joint names, tried in this order.
BUILT_IN = (CMU31, ASF31, CMU_REEXPORT, DAZ, BANDAI)


def detect_rig(bvh: Bvh) -> Rig | None:
    """The built-in rig whose joints the BVH has (``None`` when none fits)."""
    names = set(bvh.names)
    for rig in BUILT_IN:
        if rig.names() <= names:
            return rig
    return None


def parse_units(value: str | float | None, source: str | Path | None = None) -> float | None:
    """Metres per file unit from a unit name (:data:`UNITS`) or a positive number; ``None`` stays."""
    if value is None:
        return None
    if isinstance(value, str) and value.strip().lower() in UNITS:
        return UNITS[value.strip().lower()]
    try:
        factor = float(value)
    except (TypeError, ValueError):
        raise FormatError(f"units {value!r}: give one of {', '.join(UNITS)} or metres per file unit", source) from None
    if not np.isfinite(factor) or factor <= 0:
        raise FormatError(f"units must be positive, got {value!r}", source)
    return factor


def read_rig(path: str | Path) -> Rig:
    """A user's rig map from JSON (module docstring); every SMPL joint must be named."""
    from intergen_phys.fileio import read_option_text

    path = Path(path)
    try:
        spec = json.loads(read_option_text(path, "rig"))
    except json.JSONDecodeError as err:
        raise FormatError(f"not a JSON rig map ({err})", path) from None
    if not isinstance(spec, dict) or not isinstance(spec.get("joints"), dict):
        raise FormatError('a rig map is a JSON object with "joints": {SMPL joint: source joint, ...}', path)
    joints = spec["joints"]
    unknown = sorted(set(joints) - set(JOINT_NAMES))
    if unknown:
        raise FormatError(f"unknown SMPL joint(s) {unknown}; the 22 are {', '.join(JOINT_NAMES)}", path)
    missing = [n for n in JOINT_NAMES if n not in joints]
    if missing:
        raise FormatError(f"the map does not place SMPL joint(s) {missing}", path)
    points: dict[int, Point] = {}
    for name, value in joints.items():
        if isinstance(value, str) and value:
            points[JOINT_NAMES.index(name)] = value
        elif (isinstance(value, list) and len(value) == 3 and all(isinstance(v, str) for v in value[:2])
              and isinstance(value[2], (int, float))):
            points[JOINT_NAMES.index(name)] = (value[0], value[1], float(value[2]))
        else:
            raise FormatError(f"{name}: give a joint name or [joint_a, joint_b, fraction], got {value!r}", path)
    return Rig(str(spec.get("name", path.stem)), parse_units(spec.get("units"), path), points)


#: A standing adult's hip-to-ankle length (m), the yardstick for recognising units.
ADULT_LEG_M = 0.8


def recognise_units(joints: np.ndarray, source: str | Path | None = None) -> float:
    """Metres per file unit of SMPL-22 ``joints`` ``(F, 22, 3)`` in file units
    (:func:`joints_in_file_units`): the unit whose legs (the median hip-to-ankle distance over frames
    and both legs) come closest to an adult's in log ratio: m, cm, mm, inch or ASF units are 2.2x
    or more apart, and real legs are within 1.5x of 0.8 m."""
    leg = float(np.median(np.linalg.norm(joints[:, [1, 2]] - joints[:, [7, 8]], axis=-1)))
    if not np.isfinite(leg) or leg <= 0:
        raise FormatError("cannot recognise the units: the legs have no length", source)
    factor = min(UNITS.values(), key=lambda unit: abs(np.log(leg * unit / ADULT_LEG_M)))
    if abs(np.log(leg * factor / ADULT_LEG_M)) > np.log(2.0):
        raise FormatError(f"cannot recognise the units: legs of {leg:.4g} file units fit none of "
                          f"{', '.join(UNITS)}; give --units", source)
    return factor


def joints_in_file_units(bvh: Bvh, rig: Rig) -> np.ndarray:
    """SMPL-22 positions ``(F, 22, 3)`` in the file's units and frame; unmapped joints named."""
    missing = sorted(rig.names() - set(bvh.names))
    if missing:
        raise FormatError(f"the {rig.name} rig needs joint(s) {missing}, which this BVH does not have", bvh.source)
    fk_pos, fk_rot = bvh.forward_kinematics()
    ends = bvh.end_site_positions(fk_pos, fk_rot)
    lookup = {name: fk_pos[:, k] for k, name in enumerate(bvh.names)}
    for name, (a, b) in rig.midpoints.items():
        lookup[name] = 0.5 * (lookup[a] + lookup[b])

    def point(ref: str) -> np.ndarray:
        if ref.endswith("/end"):
            name = ref.split("/")[0]
            if name not in ends:
                raise FormatError(f"joint {name!r} has no End Site", bvh.source)
            return ends[name]
        return lookup[ref]

    out = np.zeros((fk_pos.shape[0], 22, 3))
    for smpl, spec in rig.points.items():
        if isinstance(spec, str):
            out[:, smpl] = point(spec)
        else:
            a, b, frac = spec
            out[:, smpl] = point(a) + frac * (point(b) - point(a))
    return out


def rig_to_smpl22(bvh: Bvh, rig: Rig, unit_to_m: float | None = None) -> tuple[np.ndarray, float]:
    """SMPL-22 positions ``(F, 22, 3)`` in metres (Y-up, the file's frame rate) and the metres per
    file unit used: ``unit_to_m`` when given (``--units``), else the rig's, else recognised."""
    joints = joints_in_file_units(bvh, rig)
    factor = unit_to_m if unit_to_m is not None else rig.unit_to_m
    if factor is None:
        factor = recognise_units(joints, bvh.source)
    return joints * factor, factor

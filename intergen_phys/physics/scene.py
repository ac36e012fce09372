"""The two-person MuJoCo scene: an SMPL-22 capsule humanoid per person, sized per clip.

Each person is a tree of bodies, one per SMPL-22 joint, named ``<prefix><joint>`` (prefixes
``a_`` and ``b_``): a free joint at the pelvis and a ball joint at every other joint. The
children of the two branching joints (pelvis -> hips/spine, spine3 -> neck/collars) hang from
a zero-length helper body with its own ball joint (``<prefix><child>_attach``), so every
child's direction is reproduced exactly and retargeting leaves no residual beyond the clip's
own frame-to-frame bone-length changes.

Geometry (``SEGMENTS``): capsules along the bones with anthropometric radii, a heel-to-toe
capsule per foot whose underside is the sole, a capsule per hand beyond the wrist, a sphere for the head. Masses
follow from MuJoCo's default density (1000 kg/m^3). Sizes scale with the person's leg length (the
part every rig places alike; :func:`_shape_scale` says why not each part's own bone). The hand
continues the forearm to the fingertips, :func:`hand_length` (0.108 of stature, stature from the
leg; Drillis & Contini's segment fractions in Winter, *Biomechanics and Motor Control of Human
Movement*, 4th ed., Fig. 4.1); where it points is not in the clip, which :mod:`.hands` allows for.
The sole is level with the toe joint: clips follow the InterHuman floor rule (the lowest joint
at y = 0), so a planted toe joint marks the floor.

Collision filtering (contype/conaffinity): floor 1/6, person A 2/5, person B 4/3, so MuJoCo
reports person-person and person-floor contacts and no self-contact. Every person geom has
``margin`` (default 2 cm), so pairs closer than that are reported with their distance too.

MuJoCo is Z-up; this module converts the skeleton with :mod:`.frame` and nothing else does.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources

import mujoco
import numpy as np

from intergen_phys.motion.skeleton import (
    BONES,
    CHILDREN,
    JOINT_NAMES,
    NUM_JOINTS,
    PARENTS,
    REST_OFFSETS,
    bone_lengths,
    rest_positions,
    scaled_offsets,
)
from intergen_phys.physics.frame import to_zup

PREFIXES = ("a_", "b_")
ATTACHED_PARENTS = tuple(j for j in range(NUM_JOINTS) if len(CHILDREN[j]) > 1)  # pelvis, spine3
HELPER_CHILDREN = tuple(c for p in ATTACHED_PARENTS for c in CHILDREN[p])
DEFAULT_MARGIN_M = 0.02
SCENE_NAME = "intergen_phys_two_person"  # the compiled scene's model name
COLORS = ((0.25, 0.45, 0.85, 1.0), (0.9, 0.55, 0.2, 1.0))

# (name, body joint, (start joint, start offset), (end joint, end offset), radius), metres,
# offsets in the project's Y-up rest frame (+Z forward). Special cases: "hand" extends the
# forearm beyond the wrist; "heel"/"toe" put the foot's underside at the toe joint's height
# in the rest pose (the InterHuman floor rule puts the lowest joint of a clip at y = 0, so a
# planted foot's toe joint is the sole), heel 5 cm behind the ankle, toe 2 cm past the joint.
SEGMENTS: tuple = (
    ("hips", 0, (1, (0, 0, 0)), (2, (0, 0, 0)), 0.085),
    ("belly", 0, (0, (0, 0, 0)), (3, (0, 0, 0)), 0.09),
    ("L_thigh", 1, (1, (0, 0, 0)), (4, (0, 0, 0)), 0.07),
    ("R_thigh", 2, (2, (0, 0, 0)), (5, (0, 0, 0)), 0.07),
    ("waist", 3, (3, (0, 0, 0)), (6, (0, 0, 0)), 0.09),
    ("L_shin", 4, (4, (0, 0, 0)), (7, (0, 0.02, 0)), 0.045),  # ends above the ankle: the foot
    ("R_shin", 5, (5, (0, 0, 0)), (8, (0, 0.02, 0)), 0.045),  # capsule carries the sole
    ("chest", 6, (6, (0, 0, 0)), (9, (0, 0, 0)), 0.10),
    ("L_foot", 7, (7, "heel"), (10, "toe"), 0.025),
    ("R_foot", 8, (8, "heel"), (11, "toe"), 0.025),
    ("upper_chest", 9, (9, (0, 0, 0)), (12, (0, 0, 0)), 0.075),
    ("shoulders", 9, (13, (0, 0, 0)), (14, (0, 0, 0)), 0.06),
    ("neck", 12, (12, (0, 0, 0)), (15, (0, 0, 0)), 0.05),
    ("L_clavicle", 13, (13, (0, 0, 0)), (16, (0, 0, 0)), 0.05),
    ("R_clavicle", 14, (14, (0, 0, 0)), (17, (0, 0, 0)), 0.05),
    ("head", 15, (15, (0, 0.08, 0.02)), (15, (0, 0.08, 0.02)), 0.10),
    ("L_upper_arm", 16, (16, (0, 0, 0)), (18, (0, 0, 0)), 0.045),
    ("R_upper_arm", 17, (17, (0, 0, 0)), (19, (0, 0, 0)), 0.045),
    ("L_forearm", 18, (18, (0, 0, 0)), (20, (0, 0, 0)), 0.035),
    ("R_forearm", 19, (19, (0, 0, 0)), (21, (0, 0, 0)), 0.035),
    ("L_hand", 20, (20, (0, 0, 0)), (20, "hand"), 0.03),
    ("R_hand", 21, (21, (0, 0, 0)), (21, "hand"), 0.03),
)
HAND_PER_LEG = 0.108 / 0.491  # hand over hip-to-ankle length, both fractions of stature (Drillis & Contini)
HEEL_BACK_M = 0.05
TOE_FORWARD_M = 0.02
FOOT_SEGMENTS = ("L_foot", "R_foot")
HAND_SEGMENTS = ("L_hand", "R_hand")

_NO_FROMTO = [np.nan, 0, 0, 0, 0, 0]  # MjSpec's "no fromto": the geom is placed by pos
_LEG = [i for i, (p, c) in enumerate(BONES) if c in (1, 4, 7)]  # hip offset, thigh, shin


def clip_bone_lengths(joints: np.ndarray) -> np.ndarray:
    """Per-person median bone lengths ``(P, 21)`` (m) of joints ``(P, T, 22, 3)``."""
    return np.median(bone_lengths(joints), axis=1)


def _shape_scale(offsets: np.ndarray) -> float:
    """Leg length relative to the reference skeleton, clamped to [0.7, 1.3]: the person's size.

    The leg, not each part's own bone: rigs place the spine, collar and elbow joints differently
    (CMU's pelvis-to-neck is 0.7 of SMPL's and its forearm 0.8, Bandai's shoulder width 0.7, for
    people of ordinary build), so sizing parts by their own bones would shrink real torsos by 30 %.
    """
    rest = np.linalg.norm(REST_OFFSETS[[1, 4, 7]], axis=-1).sum()
    return float(np.clip(np.linalg.norm(offsets[[1, 4, 7]], axis=-1).sum() / rest, 0.7, 1.3))


def hand_length(offsets: np.ndarray) -> float:
    """Wrist to fingertip (m) of a person with rest offsets ``(22, 3)``: 0.108 of stature, stature
    from the hip-to-ankle length (0.491 of stature; Drillis & Contini)."""
    return float(HAND_PER_LEG * np.linalg.norm(offsets[[4, 7]], axis=-1).sum())


def segment_points(offsets: np.ndarray) -> dict[str, tuple[int, np.ndarray, np.ndarray, float]]:
    """Each segment's body, endpoints relative to that body (Y-up rest frame) and radius."""
    pos = rest_positions(offsets)
    s = _shape_scale(offsets)
    out = {}
    for name, body, (ja, oa), (jb, ob), radius in SEGMENTS:
        r = radius * s
        if oa == "heel":  # underside level with the toe joint (the child of this ankle)
            toe = CHILDREN[ja][0]
            a = pos[ja] + np.array([0.0, pos[toe, 1] - pos[ja, 1] + r, -s * HEEL_BACK_M])
        else:
            a = pos[ja] + s * np.asarray(oa, dtype=float)
        if ob == "hand":  # the capsule's tip plus its radius: the fingertips
            forearm = pos[jb] - pos[PARENTS[jb]]
            b = pos[jb] + (hand_length(offsets) - r) * forearm / np.linalg.norm(forearm)
        elif ob == "toe":
            b = pos[jb] + np.array([0.0, r, s * TOE_FORWARD_M])
        else:
            b = pos[jb] + s * np.asarray(ob, dtype=float)
        out[name] = (body, a - pos[body], b - pos[body], r)
    return out


def _give_tiny_inertia(body: mujoco.MjsBody) -> None:
    # Bodies without geoms (helpers, toes) still carry a ball joint; MuJoCo needs mass there.
    body.explicitinertial = True
    body.mass = 1e-3
    body.inertia = [1e-6, 1e-6, 1e-6]
    body.ipos, body.iquat = [0, 0, 0], [1, 0, 0, 0]  # set explicitly, or to_xml drops the inertial


def _add_person(spec: mujoco.MjSpec, prefix: str, person: int, margin: float
                ) -> tuple[dict[int, mujoco.MjsBody], dict[str, mujoco.MjsGeom]]:
    """One humanoid's bodies, joints and geoms, unsized (:func:`_size_person` sizes them): its
    bodies by SMPL joint and its geoms by segment name."""
    contype, conaffinity = ((2, 5), (4, 3))[person]
    bodies: dict[int, mujoco.MjsBody] = {}
    root = spec.worldbody.add_body(name=f"{prefix}{JOINT_NAMES[0]}", pos=[0, 0, 1])
    root.add_freejoint(name=f"{prefix}root")
    bodies[0] = root
    for j in range(1, NUM_JOINTS):
        parent = bodies[PARENTS[j]]
        if j in HELPER_CHILDREN:
            parent = parent.add_body(name=f"{prefix}{JOINT_NAMES[j]}_attach", pos=[0, 0, 0])
            parent.add_joint(name=f"{prefix}{JOINT_NAMES[j]}_attach", type=mujoco.mjtJoint.mjJNT_BALL)
            _give_tiny_inertia(parent)
        body = parent.add_body(name=f"{prefix}{JOINT_NAMES[j]}")
        body.add_joint(name=f"{prefix}{JOINT_NAMES[j]}", type=mujoco.mjtJoint.mjJNT_BALL)
        bodies[j] = body
    with_geoms = {seg[1] for seg in SEGMENTS}
    for j, body in bodies.items():
        if j not in with_geoms:
            _give_tiny_inertia(body)
    geoms = {name: bodies[body].add_geom(name=f"{prefix}{name}", contype=contype, conaffinity=conaffinity,
                                         margin=margin, rgba=list(COLORS[person]), condim=3)
             for name, body, *_ in SEGMENTS}
    return bodies, geoms


def _size_person(bodies: dict[int, mujoco.MjsBody], geoms: dict[str, mujoco.MjsGeom], offsets: np.ndarray) -> None:
    """Size one humanoid of :func:`_add_person` by its rest offsets ``(22, 3)`` (m, Y-up)."""
    for j in range(1, NUM_JOINTS):
        bodies[j].pos = to_zup(offsets[j]).tolist()
    for name, (_, a, b, radius) in segment_points(offsets).items():
        geom = geoms[name]
        geom.size = [radius, 0, 0]
        if (np.abs(a - b) <= 1e-8 + 1e-5 * np.abs(b)).all():  # the head, or a 0-length bone (np.allclose: 10x slower)
            geom.type, geom.pos, geom.fromto = mujoco.mjtGeom.mjGEOM_SPHERE, to_zup(a).tolist(), _NO_FROMTO
        else:
            geom.type, geom.pos, geom.fromto = mujoco.mjtGeom.mjGEOM_CAPSULE, [0, 0, 0], [*to_zup(a), *to_zup(b)]


def _world_spec(name: str) -> mujoco.MjSpec:
    """The scene without persons: floor, lights, cameras."""
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.option.timestep = 1.0 / 240.0
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 720
    tex = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.82, 0.84, 0.86],
                           rgb2=[0.68, 0.7, 0.72], width=512, height=512)
    mat = spec.add_material(name="grid", texrepeat=[8, 8], reflectance=0.05)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], material="grid",
                            contype=1, conaffinity=6, condim=3)
    spec.worldbody.add_light(name="key", pos=[0, -3, 5], dir=[0, 0.5, -1], diffuse=[0.8, 0.8, 0.8])
    spec.worldbody.add_light(name="fill", pos=[3, 3, 4], dir=[-0.5, -0.5, -1], diffuse=[0.4, 0.4, 0.4])
    spec.worldbody.add_camera(name="side", pos=[0, -5.5, 1.6], xyaxes=[1, 0, 0, 0, 0.28, 1])
    spec.worldbody.add_camera(name="top", pos=[0, 0, 7], xyaxes=[1, 0, 0, 0, 1, 0])
    return spec


def _person_offsets(lengths: np.ndarray | None, persons: int) -> np.ndarray:
    """Rest offsets ``(persons, 22, 3)`` (m, Y-up) from bone lengths ``(persons, 21)`` (None: the reference)."""
    return np.stack([scaled_offsets(None if lengths is None else lengths[p]) for p in range(persons)])


def build_spec(lengths: np.ndarray | None = None, persons: int = 2, margin: float = DEFAULT_MARGIN_M,
               name: str = SCENE_NAME) -> mujoco.MjSpec:
    """The scene as an ``MjSpec``: floor, lights, cameras and ``persons`` humanoids.

    ``lengths`` ``(persons, 21)`` bone lengths (m, ``BONES`` order); ``None`` uses the
    reference skeleton for everyone.
    """
    spec = _world_spec(name)
    for p, offsets in enumerate(_person_offsets(lengths, persons)):
        _size_person(*_add_person(spec, PREFIXES[p], p, margin), offsets)
    return spec


@dataclass
class Scene:
    """A compiled scene and the index tables the retargeting and metrics need.

    ``offsets`` (P, 22, 3): each person's rest offsets (Y-up) the bodies were built from.
    ``root_qpos`` (P,), ``ball_qpos`` (P, 22) (-1 for the pelvis) and ``attach_qpos`` (P, 22)
    (-1 except helper children) are qpos addresses looked up by joint name.
    ``joint_body`` (P, 22): body id of every SMPL joint; ``person_bodies``: every body id of each
    person (helpers included). ``geom_person`` (ngeom,): -1 floor, 0 or 1.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    offsets: np.ndarray
    root_qpos: np.ndarray
    ball_qpos: np.ndarray
    attach_qpos: np.ndarray
    joint_body: np.ndarray
    geom_person: np.ndarray
    geom_names: list[str]
    margin: float
    person_bodies: list[np.ndarray]
    lengths: np.ndarray | None = field(default=None, repr=False)  # (P, 21) what it was built from

    @property
    def persons(self) -> int:
        return self.offsets.shape[0]

    @cached_property
    def spec(self) -> mujoco.MjSpec:
        """This scene's own ``MjSpec`` (built when first asked: the model was compiled from a
        template shared by every scene of its kind, :func:`build_scene`), for export and keyframes."""
        return build_spec(self.lengths, self.persons, self.margin)

    def between_persons(self, geom_pairs: np.ndarray) -> np.ndarray:
        """Which contacts ``(N, 2)`` geom pairs join a geom of one person to one of the other."""
        a, b = self.geom_person[geom_pairs[:, 0]], self.geom_person[geom_pairs[:, 1]]
        return (a >= 0) & (b >= 0) & (a != b)

    def between_bodies(self, geom_pairs: np.ndarray) -> np.ndarray:
        """As :meth:`between_persons`, without the pairs that involve a hand (whose pose the clip
        does not hold: :mod:`.hands` judges those)."""
        hand = np.isin(geom_pairs, self.hand_geoms).any(axis=1)
        return self.between_persons(geom_pairs) & ~hand

    @cached_property
    def hand_geoms(self) -> np.ndarray:
        """Every person's hand geom ids (looked up once: the audit asks per measure, several times)."""
        return np.concatenate([self.geom_ids(p, HAND_SEGMENTS) for p in range(self.persons)])

    def geom_ids(self, person: int, segments: tuple[str, ...]) -> np.ndarray:
        return np.array([self.geom_names.index(f"{PREFIXES[person]}{s}") for s in segments])

    def to_xml(self) -> str:
        return self.spec.to_xml()


@dataclass
class _Template:
    """A scene kind (persons, margin): a spec whose humanoids are resized for every scene, and the
    index tables of its compiled model, which its size does not change."""

    spec: mujoco.MjSpec
    people: list[tuple[dict[int, mujoco.MjsBody], dict[str, mujoco.MjsGeom]]]
    tables: dict


_TEMPLATES: dict[tuple[int, float], _Template] = {}
_TEMPLATE_LOCK = threading.Lock()  # one resize-and-compile at a time per process


def _index_tables(model: mujoco.MjModel, persons: int) -> dict:
    """qpos addresses, body and geom ids by name (see :class:`Scene`)."""
    name = lambda kind, n: mujoco.mj_name2id(model, kind, n)  # noqa: E731
    jnt, body = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY
    root = np.zeros(persons, dtype=int)
    ball = -np.ones((persons, NUM_JOINTS), dtype=int)
    attach = -np.ones((persons, NUM_JOINTS), dtype=int)
    joint_body = np.zeros((persons, NUM_JOINTS), dtype=int)
    for p in range(persons):
        pre = PREFIXES[p]
        root[p] = model.jnt_qposadr[name(jnt, f"{pre}root")]
        for j in range(NUM_JOINTS):
            joint_body[p, j] = name(body, f"{pre}{JOINT_NAMES[j]}")
            if j:
                ball[p, j] = model.jnt_qposadr[name(jnt, f"{pre}{JOINT_NAMES[j]}")]
            if j in HELPER_CHILDREN:
                attach[p, j] = model.jnt_qposadr[name(jnt, f"{pre}{JOINT_NAMES[j]}_attach")]
    geom_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom)]
    geom_person = np.array([PREFIXES.index(n[:2]) if n[:2] in PREFIXES else -1 for n in geom_names])
    body_names = [mujoco.mj_id2name(model, body, b) or "" for b in range(model.nbody)]
    person_bodies = [np.array([b for b, n in enumerate(body_names) if n.startswith(PREFIXES[p])])
                     for p in range(persons)]
    return dict(root_qpos=root, ball_qpos=ball, attach_qpos=attach, joint_body=joint_body, geom_person=geom_person,
                geom_names=geom_names, person_bodies=person_bodies)


def _template(persons: int, margin: float) -> _Template:
    """The template of a scene kind, made on first use (call under :data:`_TEMPLATE_LOCK`)."""
    key = (persons, float(margin))
    if key not in _TEMPLATES:
        spec = _world_spec(SCENE_NAME)
        people = [_add_person(spec, PREFIXES[p], p, margin) for p in range(persons)]
        for person, offsets in zip(people, _person_offsets(None, persons)):
            _size_person(*person, offsets)
        _TEMPLATES[key] = _Template(spec, people, _index_tables(spec.compile(), persons))
    return _TEMPLATES[key]


def build_scene(lengths: np.ndarray | None = None, persons: int = 2, margin: float = DEFAULT_MARGIN_M) -> Scene:
    """Compile the scene for bone lengths ``(persons, 21)`` (see :func:`clip_bone_lengths`).

    Every scene of one kind (persons, margin) has the same bodies, joints and geoms in the same
    order; only sizes differ. So one template spec per kind is resized and compiled (a model
    equal to a fresh :func:`build_spec`'s, tested) instead of building a spec per clip, which
    cost two thirds of the scene's 16 ms, and its name lookups are done once."""
    if lengths is not None:
        lengths = np.asarray(lengths, dtype=np.float64).reshape(persons, NUM_JOINTS - 1)
    offsets = _person_offsets(lengths, persons)
    with _TEMPLATE_LOCK:
        template = _template(persons, margin)
        for person, person_offsets in zip(template.people, offsets):
            _size_person(*person, person_offsets)
        model = template.spec.compile()
    tables = template.tables
    return Scene(model, mujoco.MjData(model), offsets, margin=margin, lengths=lengths,
                 **{k: (v.copy() if isinstance(v, np.ndarray) else list(v)) for k, v in tables.items()})


def shipped_xml(name: str) -> str:
    """Text of a shipped MJCF file in ``humanoid_xml/`` (``humanoid.xml`` or ``two_person_scene.xml``)."""
    return (resources.files("humanoid_xml") / name).read_text(encoding="utf-8")


@dataclass
class PoseResult:
    """What MuJoCo computed for every frame of a ``qpos`` sequence (Z-up world frame).

    ``body_xpos`` (T, nbody, 3), ``body_xipos`` (T, nbody, 3) (the bodies' centres of mass) and
    ``geom_xpos`` (T, ngeom, 3) m, ``geom_xmat`` (T, ngeom, 3, 3).
    Contacts are flattened over frames: ``contact_frame`` (C,), ``contact_geom`` (C, 2),
    ``contact_dist`` (C,) m (negative = penetration depth), ``contact_pos`` (C, 3),
    ``contact_normal`` (C, 3) (from geom 1 to geom 2).
    """

    body_xpos: np.ndarray
    body_xipos: np.ndarray
    geom_xpos: np.ndarray
    geom_xmat: np.ndarray
    contact_frame: np.ndarray
    contact_geom: np.ndarray
    contact_dist: np.ndarray
    contact_pos: np.ndarray
    contact_normal: np.ndarray


def run_poses(scene: Scene, qpos: np.ndarray) -> PoseResult:
    """``mj_kinematics`` + ``mj_collision`` per frame (no dynamics): poses and contacts."""
    m, d = scene.model, scene.data
    frames = qpos.shape[0]
    body = np.empty((frames, m.nbody, 3))
    ibody = np.empty((frames, m.nbody, 3))
    gpos = np.empty((frames, m.ngeom, 3))
    gmat = np.empty((frames, m.ngeom, 9))
    cf, cg, cd, cp, cn = [], [], [], [], []
    for t in range(frames):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        body[t], ibody[t], gpos[t], gmat[t] = d.xpos, d.xipos, d.geom_xpos, d.geom_xmat
        n = d.ncon
        if n:
            con = d.contact
            cf.append(np.full(n, t))
            cg.append(con.geom[:n].copy())
            cd.append(con.dist[:n].copy())
            cp.append(con.pos[:n].copy())
            cn.append(con.frame[:n, :3].copy())
    cat = lambda parts, shape: np.concatenate(parts) if parts else np.zeros(shape)  # noqa: E731
    return PoseResult(body, ibody, gpos, gmat.reshape(frames, m.ngeom, 3, 3), cat(cf, (0,)).astype(int),
                      cat(cg, (0, 2)).astype(int), cat(cd, (0,)), cat(cp, (0, 3)), cat(cn, (0, 3)))

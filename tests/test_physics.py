"""The MuJoCo scene, retargeting and metrics: analytic cases with known answers, then real CMU clips."""

import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from intergen_phys.data.synthetic import example_pair
from intergen_phys.errors import ClipError
from intergen_phys.motion.skeleton import REST_OFFSETS, rest_pose
from intergen_phys.physics.metrics import MetricParams, measure
from intergen_phys.physics.retarget import fk_error, retarget, scene_for
from intergen_phys.physics.scene import SEGMENTS, shipped_xml

ROOT = Path(__file__).resolve().parents[1]
CHEST_RADIUS = dict((s[0], s[4]) for s in SEGMENTS)["chest"]


def standing(frames=20, offset=(0.0, 0.0, 0.0)):
    """The reference skeleton standing still, lowest joint on the floor, shifted by ``offset`` (m)."""
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    return np.repeat((pose + np.asarray(offset))[None], frames, axis=0)


def test_shipped_xml_is_what_the_builder_makes():
    spec = importlib.util.spec_from_file_location("write_humanoid_xml", ROOT / "scripts" / "write_humanoid_xml.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for name, text in module.render().items():
        assert shipped_xml(name) == text, f"{name} is stale: run python scripts/write_humanoid_xml.py"


def test_scene_is_sized_per_clip_and_filters_collisions():
    joints = example_pair().joints
    scene = scene_for(joints)
    assert scene.model.nbody == 1 + 2 * (22 + 6)
    floor = scene.geom_names.index("floor")
    m = scene.model
    a, b = scene.geom_ids(0, ("chest",))[0], scene.geom_ids(1, ("chest",))[0]
    a2 = scene.geom_ids(0, ("L_hand",))[0]
    collide = lambda g, h: bool(m.geom_contype[g] & m.geom_conaffinity[h] or m.geom_contype[h] & m.geom_conaffinity[g])  # noqa: E731
    assert collide(a, b) and collide(a, floor) and collide(b, floor) and not collide(a, a2)
    assert 40 < m.body_subtreemass[scene.joint_body[0, 0]] < 120  # kg, from density


def test_retarget_reproduces_joints():
    mean, worst = fk_error(example_pair().joints)  # rigid synthetic skeleton: exact
    assert worst < 1e-6
    scene = scene_for(example_pair().joints)
    with pytest.raises(ClipError, match="NaN"):
        retarget(scene, np.full((2, 5, 22, 3), np.nan))
    with pytest.raises(ClipError, match=r"\(2, T, 22, 3\)"):
        retarget(scene, np.zeros((2, 5, 21, 3)))


def test_known_overlap_depth():
    shift = np.array([0, 0, 0.15])  # person B stands 15 cm in front of A, facing the same way
    joints = np.stack([standing(), standing(offset=shift)])
    m = measure(joints, 30.0).metrics
    # Two parallel copies of the chest capsule (spine2 -> spine3, leaning forward): their axes
    # are |shift| projected off the axis apart, so they overlap by 2 r minus that.
    axis = REST_OFFSETS[9] / np.linalg.norm(REST_OFFSETS[9])
    apart = np.linalg.norm(shift - shift.dot(axis) * axis)
    assert m["penetration_max_m"] == pytest.approx(2 * CHEST_RADIUS - apart, abs=0.002)
    assert next(iter(m["penetration_pairs"])) == "a_chest|b_chest"
    # Moving B along the pelvis line until the chests part takes 2 r / sin(angle to the axis) - 15 cm;
    # another pair may need more.
    chest_alone = 2 * CHEST_RADIUS / np.sqrt(1 - axis[2] ** 2) - 0.15
    assert m["separation_depth_max_m"] >= chest_alone - 0.002
    assert m["penetration_frame_ratio"] == 1.0 and m["min_distance_m"] < 0


@pytest.mark.parametrize("closer", [0.01, 0.04])
def test_penetration_depth_grows_with_the_overlap_it_is_given(closer):
    """The separation depth is a distance along the pelvis line: 1 or 4 cm closer is exactly that much deeper."""
    at = lambda z: measure(np.stack([standing(), standing(offset=(0, 0, z))]), 30.0).metrics  # noqa: E731
    deeper = at(0.15 - closer)["separation_depth_max_m"] - at(0.15)["separation_depth_max_m"]
    assert deeper == pytest.approx(closer, abs=1e-3)


def test_metric_tolerances_from_both_sides():
    """Penetration counted above 1 cm, contact within 2 cm, float above 5 mm: each tolerance just
    inside and just outside the value the scene measures."""
    overlapping = np.stack([standing(), standing(offset=(0, 0, 0.15))])
    depth = measure(overlapping, 30.0).metrics["penetration_max_m"]
    assert depth > 0.01  # the default tolerance counts it
    counted = lambda tol: measure(overlapping, 30.0, params=MetricParams(penetration_tolerance_m=tol))  # noqa: E731
    assert counted(depth - 1e-4).metrics["penetration_frame_ratio"] == 1.0
    assert counted(depth + 1e-4).metrics["penetration_frame_ratio"] == 0.0
    # contact: a gap between the persons just inside / outside the contact distance
    gap_pair = lambda dx: np.stack([standing(), standing(offset=(dx, 0, 0))])  # noqa: E731
    base = measure(gap_pair(1.9), 30.0).metrics["min_distance_m"]  # T-pose hands, side by side
    for gap, touching in ((0.015, 1.0), (0.025, 0.0)):
        joints = gap_pair(1.9 - (base - gap))
        m = measure(joints, 30.0).metrics
        assert m["min_distance_m"] == pytest.approx(gap, abs=2e-4)
        assert m["contact_frame_ratio"] == touching, gap
    # float: PhysDiff's float counts the lowest point's height above 5 mm
    for lift, expected in ((0.004, 0.0), (0.006, 6.0)):
        m = measure(standing(offset=(0, lift, 0))[None], 30.0).metrics
        assert m["float_mm"] == pytest.approx(expected, abs=0.2), lift


def test_far_apart_persons_neither_touch_nor_penetrate():
    m = measure(np.stack([standing(), standing(offset=(3.0, 0, 0))]), 30.0).metrics
    assert m["penetration_max_m"] == 0 and m["contact_frame_ratio"] == 0 and m["contact_events"] == []
    assert 1.0 < m["min_distance_m"] < 3.0  # 3 m between pelvises, less the T-pose arms


def test_standing_on_the_floor_and_lifted():
    grounded = measure(standing()[None], 30.0).metrics
    assert grounded["float_mm"] == 0 and grounded["ground_penetrate_mm"] < 1.0
    lifted = measure(standing(offset=(0, 0.10, 0))[None], 30.0).metrics
    assert lifted["float_mm"] == pytest.approx(100.0, abs=1.0) and lifted["ground_penetrate_mm"] == 0
    sunk = measure(standing(offset=(0, -0.03, 0))[None], 30.0).metrics
    assert sunk["ground_penetrate_mm"] == pytest.approx(30.0, abs=1.0)
    assert sunk["skate_mm"] == 0 and sunk["skate_ratio"] == 0 and sunk["jitter"] < 1e-6


@pytest.mark.parametrize("speed", [0.3, 0.7, 0.9])
def test_dragged_planted_feet_skate(speed):
    fps, frames = 30.0, 60
    joints = standing(frames) + np.arange(frames)[:, None, None] * np.array([speed / fps, 0, 0])
    m = measure(joints[None], fps).metrics
    assert m["skate_mm"] == pytest.approx(1000 * speed / fps, rel=1e-3)
    steps = frames - 1
    # GMD: speed and its 5-frame average (zero padded: 3/5 and 4/5 of the speed at the two
    # steps nearest each end) above 0.5 m/s.
    counted = sum(f * speed > 0.5 for f in (0.6, 0.8)) * 2 + (steps - 4) * (speed > 0.5)
    expected = counted / steps
    assert m["skate_ratio"] == pytest.approx(expected)


def test_foot_contact_agreement_with_clip_channels():
    clip = example_pair()
    from intergen_phys.motion.representation import joints_to_features

    features = np.stack([joints_to_features(j, keep_length=True) for j in clip.joints])
    m = measure(clip.joints, clip.fps, features).metrics
    assert 0.5 < m["foot_contact_agreement"] <= 1.0


# ------------------------------------------------------------------ real capture

def test_handshake_pair(cmu_dir):
    from intergen_phys.formats.convert import load_input

    clip = load_input([cmu_dir / "pairs" / "18_01.bvh", cmu_dir / "pairs" / "19_01.bvh"])
    mean, worst = fk_error(clip.joints)
    assert mean < 0.002 and worst < 0.01  # only the capture's own bone-length changes remain
    result = measure(clip.joints, clip.fps)
    m = result.metrics
    assert m["penetration_max_m"] < 0.02
    # The hands meet during the handshake (frames 16-48 at 30 fps) and are the closest pair.
    distance = result.per_frame["min_distance_m"]
    assert distance[16:48].max() < 0.2 and distance[:5].min() > 0.5
    assert m["contact_events"] and all(e["pairs"] == ["a_R_hand|b_R_hand"] for e in m["contact_events"])
    assert all(e["start"] >= 16 and e["end"] <= 48 for e in m["contact_events"])


def _descriptions(cmu_dir):
    with open(cmu_dir / "cmu-mocap-index.csv", encoding="latin-1") as handle:
        return {r[0]: r[1].lower() for r in csv.reader(handle) if len(r) > 1 and "_" in r[0]}


def test_real_walking_and_running_on_the_floor(cmu_dir):
    from intergen_phys.formats.convert import load_input

    text = _descriptions(cmu_dir)
    checked = 0
    for path in sorted((cmu_dir / "single").glob("*.bvh")):
        kind = text.get(path.stem, "")
        if not ("walk" in kind or "run" in kind) or "uneven" in kind or path.stem == "09_10":
            continue  # uneven terrain has no floor plane; 09_10 ("run") leaves the floor by 0.6 m
        clip = load_input([path])
        m = measure(clip.joints, clip.fps, params=MetricParams()).metrics
        assert m["ground_penetrate_mm"] < 20, path.stem
        # Walking always keeps a foot down; running has flight phases, which Float counts.
        assert m["float_mm"] < (20 if "walk" in kind else 35), path.stem
        # GMD's skate ratio is NOT below 0.05 on this capture (0.01-0.48): at 30 fps the CMU toe
        # joint passes within 5 cm of the floor at > 0.5 m/s in swing and while rolling off at
        # toe-off; see the README. It stays below 0.5, which a broken retarget would not.
        assert m["skate_ratio"] < 0.5, path.stem
        checked += 1
    assert checked >= 35


@pytest.mark.parametrize("channel, foot", [(0, 0), (1, 0), (2, 1), (3, 1)])
def test_foot_contact_agreement_reads_ankle_or_toe_per_foot(channel, foot):
    from intergen_phys.motion.layout import CONTACT
    from intergen_phys.physics.metrics import foot_contact_agreement

    features = np.zeros((2, 5, 262))
    features[..., CONTACT.start + channel] = 0.51  # one channel set, just above the 0.5 cut
    physics = np.zeros((2, 5, 2), dtype=bool)
    physics[..., foot] = True
    assert foot_contact_agreement(features, physics) == 1.0
    physics[:, -1] = ~physics[:, -1]  # the last frame carries no contact: it does not count
    assert foot_contact_agreement(features, physics) == 1.0
    physics[0, 0, foot] = False  # one of 2 persons x 4 frames x 2 feet disagrees
    assert foot_contact_agreement(features, physics) == 1 - 1 / 16
    features[..., CONTACT.start + channel] = 0.5  # at the cut: not in contact
    assert foot_contact_agreement(features, np.zeros((2, 5, 2), dtype=bool)) == 1.0


def test_the_separation_is_the_first_shift_that_leaves_a_pair_apart():
    """``separation_along`` (bisection on the interval of overlapping shifts) against a dense scan
    of 0.1 mm steps, on random overlapping capsule pairs, deep and shallow; a pair apart at 0
    needs no shift, one still inside at ``max_shift`` gets ``max_shift``."""
    from intergen_phys.physics.capsules import capsule_distance, separation_along

    rng = np.random.default_rng(3)
    n = 200
    pa = rng.normal(0, 0.1, (n, 3))
    qa = pa + rng.normal(0, 0.2, (n, 3))
    pb = pa + rng.normal(0, 0.08, (n, 3))
    qb = pb + rng.normal(0, 0.2, (n, 3))
    ra, rb = rng.uniform(0.02, 0.08, n), rng.uniform(0.02, 0.08, n)
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    shifts = np.arange(0, 1.0 + 1e-9, 1e-4)
    offset = shifts[None, :, None] * direction[:, None]
    apart = capsule_distance(pa[:, None], qa[:, None], ra[:, None], pb[:, None] + offset, qb[:, None] + offset,
                             rb[:, None]) >= 0
    scanned = np.where(apart.any(axis=1), shifts[apart.argmax(axis=1)], 1.0)
    inside = ~apart[:, 0]
    # the overlapping shifts are one interval: once apart, a pair that overlapped at 0 stays apart
    assert all(row[row.argmax():].all() for row in apart[inside] if row.any())
    found = separation_along((pa, qa, ra), (pb, qb, rb), direction)
    assert inside.sum() > 100 and (scanned[inside] > 0.1).any()  # deep ones too
    assert np.abs(found - scanned).max() <= 1e-4 + 1e-6
    assert (found[~inside] == 0).all()
    short = separation_along((pa, qa, ra), (pb, qb, rb), direction, max_shift=0.01)
    assert (short[scanned > 0.01] == 0.01).all() and np.abs(short - np.minimum(scanned, 0.01)).max() <= 1e-4 + 1e-6


def test_a_scene_from_the_template_is_the_scene_built_afresh():
    """``build_scene`` resizes one template spec per scene kind and compiles it: every array of
    its model equals a fresh ``build_spec(...).compile()``'s, bit for bit, whatever was built
    before it (persons 1 and 2, other sizes, a bone of length 0, which is a sphere); its ``spec``
    is its own."""
    import mujoco

    from intergen_phys.physics.scene import build_scene, build_spec

    rng = np.random.default_rng(5)
    reference = np.linalg.norm(REST_OFFSETS[1:], axis=-1)
    for trial in range(5):
        persons = 1 + trial % 2
        lengths = reference[None] * rng.uniform(0.7, 1.3, (persons, 21))
        if trial == 3:
            lengths[:, 5] = 0.0  # spine1 -> spine2: the waist capsule has no length
        scene = build_scene(lengths, persons)
        fresh = build_spec(lengths, persons).compile()
        names = [k for k in dir(fresh) if not k.startswith("_") and isinstance(getattr(fresh, k), np.ndarray)]
        assert len(names) > 100
        for name in names:
            np.testing.assert_array_equal(getattr(scene.model, name), getattr(fresh, name), err_msg=name)
        assert scene.spec.to_xml() == build_spec(lengths, persons).to_xml()
    assert scene.spec is scene.spec and scene.spec is not build_scene(lengths, persons).spec
    sphere = mujoco.mjtGeom.mjGEOM_SPHERE
    zero = build_scene(np.where(np.arange(21) == 5, 0.0, reference)[None].repeat(2, 0))
    assert sum(zero.model.geom_type == sphere) == 2 + 2  # each head, and each 0-length waist
    assert sum(build_scene().model.geom_type == sphere) == 2


def test_contact_bookkeeping_counts_each_pair_once_per_frame():
    """Person-person contacts as MuJoCo reports them (two for one near-parallel pair, either
    order): the summed penetration adds each pair's deepest contact per frame, the pair depths
    keep each pair's deepest over the clip, and the near pairs are named once per frame."""
    from types import SimpleNamespace

    from intergen_phys.physics.metrics import person_contacts, summed_penetration

    names = ["a_hand", "a_chest", "b_hand", "b_chest", "floor"]
    person = np.array([0, 0, 1, 1, -1])
    scene = SimpleNamespace(model=SimpleNamespace(ngeom=len(names)), geom_names=names, geom_person=person,
                            between_bodies=lambda g: (person[g[:, 0]] >= 0) & (person[g[:, 1]] >= 0)
                            & (person[g[:, 0]] != person[g[:, 1]]))
    # frame 0: a_hand-b_chest twice (3 and 5 cm deep), b_chest-a_chest 2 cm (the other order);
    # frame 2: a_hand-b_chest 1 mm, a_chest-b_hand 1 cm apart; a contact with the floor, ignored
    poses = SimpleNamespace(body_xpos=np.zeros((3, 1, 3)), contact_frame=np.array([0, 0, 0, 2, 2, 1]),
                            contact_geom=np.array([[0, 3], [3, 0], [3, 1], [0, 3], [1, 2], [0, 4]]),
                            contact_dist=np.array([-0.03, -0.05, -0.02, -0.001, 0.01, -0.02]))
    np.testing.assert_allclose(summed_penetration(scene, poses, []), [0.07, 0.0, 0.001])
    params = MetricParams()
    contacts = person_contacts(scene, poses, [], params)
    assert contacts.pair_depth == pytest.approx({"a_hand|b_chest": 0.05, "a_chest|b_chest": 0.02})  # over 1 cm
    assert contacts.near_pairs[0] == {"a_hand|b_chest", "a_chest|b_chest"}
    assert contacts.near_pairs[1] == set() and contacts.near_pairs[2] == {"a_hand|b_chest", "a_chest|b_hand"}
    np.testing.assert_allclose(contacts.depth, [0.05, 0.0, 0.001])

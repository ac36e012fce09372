"""The rigid projection: one constrained solve per frame over both MuJoCo humanoids (mink).

The bodies are the scene's (:mod:`.scene`, sized by each person's median bone lengths, or by
the rest lengths a caller gives), so every projected frame has one set of bone lengths per
person: bone-length std 0 up to float error. Per frame, warm-started from the previous frame's
solution, differential inverse kinematics (mink, the ``daqp`` QP solver) moves both persons'
roots and joint angles to

* **track** the clip's joints (smoothed over time first where ``smoothing_s`` asks: :func:`smoothed`;
  the sampling finish does) (a position task per SMPL joint body, ``track_cost``; the elbows
  and wrists at ``forearm_cost``: the hands, which carry the touches, extend the forearms), with a
  small posture task toward the frame's retargeted angles (``posture_cost``: the joint twist
  positions cannot see), and the ankles' orientation as the audit's retargeting derives it
  (``foot_orientation_cost``), its twist about the foot's axis kept continuous
  (:func:`continuous_twist`, at most ``foot_twist_rad_s``);
* **keep planted feet planted**: where a toe is in contact (from geometry: low and slow, and
  the clip's labels when given; gaps of ``contact_gap_frames`` closed), its body is held over
  the floor where the solved toe was when the contact began (``planted_cost``); released, its
  target returns to the clip's toe at most ``catch_up_mps`` faster than that toe moves, so a
  foot leaving a pin does not snap; a planted foot the clip's toe outruns by ``stepping.lag_m``
  steps ahead, lifted, while the other is held on the floor (a person a control slides over the
  floor walks instead of being held back: :class:`.pins.FootPins`, the kinematic strength's rule
  too);
* **let runners run** (``run_stepping``, the sampling finish's): where a person runs, its low
  toes are contacts held on the floor, and its held feet step alternately in a run's rhythm
  (:func:`running_frames`; :class:`.pins.Stepping`'s ``max_step_frames``), instead of gliding
  over the floor as a network's runner does;

subject to (mink limits):

* no floor penetration beyond ``floor_tolerance_m``, no person-person penetration beyond
  ``penetration_tolerance_m`` (collision avoidance between the persons' capsules; touching is
  allowed; hands are left to bend as the audit lets them, :mod:`.hands`);
* joint angular speeds bounded by ``max_joint_speed_rad_s`` per solve, the root's turn too, and
  the root's travel per frame by the clip's own pelvis travel in that frame plus
  ``root_catch_up_mps`` / fps on each axis (:class:`RootTravelLimit`): a root held back by a
  pinned foot or a collision returns to the clip's path at that speed when released, instead of
  jumping there in one frame; with ``max_root_accel_mps2`` (the sampling finish's) also how fast
  the root gains or loses speed (:class:`RootTravelLimit`), the collision rows then looking as
  far as the root may be carried;
* every foot joint (ankles, toes) of a movable person within the speed the clip gives that
  person's fastest foot joint (:func:`foot_speed_cap_mps`, at least a step's, at most real
  capture's; :class:`FootSpeedLimit`): holding, stepping and releasing feet never makes one
  pop;
* a held person (not ``movable``) frozen exactly where the clip has it (a DOF-freezing
  equality constraint), so the other resolves every contact.

The helper joints at the branching bodies (pelvis, spine3) are held at one rotation per person
(:func:`rest_attach`, the clip's median child directions), so the trunk capsules are where the
audit puts them when it retargets the solved joints: the solve collides the bodies the audit sees.

A held toe stays at the clip's own toe height (not below the floor), or at a height the caller
gives (``solve``'s ``hold_height``: :func:`.project.project`'s settling of the stances the audit
sees sliding in a first solve, ``settle_sliding_stances``).

Deterministic: the QP is solved to the same answer from the same warm start; and causal (a
frame depends on the frames before it only), so a second solve of the same clip with more
contacts may take the first one up where they begin (``solve``'s ``resume``), to the bit the
same as solving from the first frame.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import daqp
import mink
import mujoco
import numpy as np
from mink.limits.collision_avoidance_limit import compute_contact_normal_jacobian
from mink.limits.limit import Constraint
from scipy.ndimage import gaussian_filter1d

from intergen_phys.errors import IntergenPhysError
from intergen_phys.motion.rotations import inverse_kinematics, kabsch, matrix_to_quaternion, minimal_rotation
from intergen_phys.motion.skeleton import (
    ANKLES,
    CHILDREN,
    ELBOWS,
    FOOT_JOINTS,
    JOINT_NAMES,
    NUM_JOINTS,
    TOES,
    WRISTS,
    fastest_foot_mps,
)
from intergen_phys.physics.frame import rotations_to_zup, to_zup
from intergen_phys.physics.pins import FootPins, Stepping, fill_gaps
from intergen_phys.physics.retarget import joints_from_bodies, retarget
from intergen_phys.physics.scene import ATTACHED_PARENTS, HAND_SEGMENTS, HELPER_CHILDREN, PREFIXES, Scene

HEAD = 15
LEAVES = (*TOES, HEAD, *WRISTS)  # joints without a child: their rotation is the retargeting's (identity)
FOREARM_JOINTS = (*ELBOWS, *WRISTS)
#: dofs and qpos entries of MuJoCo's joint types (free, ball, slide, hinge)
_DOF_WIDTH = {0: 6, 1: 3, 2: 1, 3: 1}
_QPOS_WIDTH = {0: 7, 1: 4, 2: 1, 3: 1}


#: How a person who runs steps in the sampling finish and ``project --run-steps`` (``RigidParams.run_stepping``):
#: its low toes held on the floor, the held foot stepping once the body is ``lag_m`` past it,
#: alternately (``support_frames = 0``: no double support), each step in at most
#: ``max_step_frames``. Measured on 64 captured last-step predictions (``scripts/eval_projection.py``
#: reruns it in full; README): skate flags 12 -> 1 of 64; a walk's rule for runners (steps only while
#: the other foot is held, no bound on a step's frames) put jitter on 11 of 64 and sank bodies.
RUN_STEPPING = Stepping(lag_m=0.35, speed_mps=1.0, speed_ratio=2.0, max_speed_mps=7.0, support_frames=0,
                        max_step_frames=3)


@dataclass(frozen=True)
class RigidParams:
    """Costs and limits of the rigid solve (metres, seconds, radians)."""

    iterations_per_frame: int = 2
    track_cost: float = 1.0
    # The forearms (elbows and wrists) carry the touches: the hand capsule extends the forearm
    # beyond the wrist, so a touch is kept only where the elbow is kept too (with the wrists
    # alone at this cost the real handshake's contact frames moved by 9-36 % with the solver's
    # settings, by 9 % at every setting with the elbows); a pinned foot moves the body, not the
    # hands.
    forearm_cost: float = 10.0
    max_iterations_per_frame: int = 6
    foot_orientation_cost: float = 3.0
    planted_cost: float = 30.0
    posture_cost: float = 1e-2
    # The QP's damping of every step (mink's Levenberg-Marquardt term): less tracks closer. On the
    # 56 CMU clips (the four real pairs included) 0.3 moved them 1.28 cm on average (45 over 1 cm)
    # and 0.1 0.81 cm (4 over 1 cm), with fewer flags than the clips have themselves (1 against 3).
    # The sampling finish keeps 0.3 (``sampling.projection.FINISH_DAMPING``).
    damping: float = 0.1
    penetration_tolerance_m: float = 0.005
    floor_tolerance_m: float = 0.002
    collision_detection_m: float = 0.03
    max_joint_speed_rad_s: float = 25.0
    catch_up_mps: float = 0.5
    root_catch_up_mps: float = 1.0  # the root's speed beyond the clip's pelvis speed, per axis
    # How fast a root gains or loses speed, at most (m/s^2, per axis; inf, the default: no bound,
    # for captures and finished clips): real capture's pelvis stays within about 3.5 g at 30 fps,
    # landings included, and a network's prediction jumps (the teleport flag's threshold is 1.5x
    # real capture's 95th percentile, 49.6 m/s^2). The sampling finish sets it
    # (``sampling.projection.FINISH_ROOT_ACCEL_MPS2``).
    max_root_accel_mps2: float = np.inf
    foot_twist_rad_s: float = 20.0  # the ankle target's twist about the foot's own axis, at most
    push_speed_mps: float = 1.0  # the fastest a collision pushes bodies apart (per solve: x dt)
    contact_gap_frames: int = 2
    stepping: Stepping = Stepping()  # a planted foot the clip's toe outruns steps (:class:`.pins.Stepping`)
    # Solve again where the audit, judging the solved clip, sees a foot slide under a standing
    # person (``metrics.sliding_stances``: the quiet stances of a foot whose drift is over the
    # slide flag's threshold) in frames no contact pinned (a toe the clip holds a few cm up, or
    # moves by its noise), those frames held at the person's planted toe height
    # (``project.project``; the second solve resumes the first at the first frame that changes).
    # Off here (captures: their slides are the capture's); on in the sampling finish (README,
    # "The finish settles ...").
    settle_sliding_stances: bool = False
    # Solve again, from the first frame where the audit, retargeting the solved joints, sees a
    # movable person's lowest point deeper under the floor than ``floor_tolerance_m``, with the
    # ankles held as the audit derives them from the first solve's joints (:func:`ankle_orientations`):
    # the solve keeps its own feet on the floor, but the audit re-derives a foot's twist from the
    # joints and can find the heel under it (``project.project``; the second solve is kept where
    # the persons penetrate each other no deeper). Off here (captures); on in the sampling finish
    # (``sampling.projection.FINISH_AUDIT_FEET``).
    audit_feet: bool = False
    # A foot joint (ankle, toe) moves no faster than the clip moves its person's fastest foot
    # joint (or a reference clip does: ``solve``'s ``speed_reference``), at least
    # ``min_foot_speed_mps`` (a step needs that; not with a reference) and at most ``max_foot_speed_mps``
    # (the feet of 186 real clips, CMU and Bandai, runs, dashes and kicks included, peak at
    # 10.3 m/s at 30 fps, but for one CMU run's 18.9 m/s glitch): the solve may hold, step and
    # release feet, but not make one pop (:class:`FootSpeedLimit`).
    limit_foot_speed: bool = True
    max_foot_speed_mps: float = 12.0
    min_foot_speed_mps: float = 2.0
    # The tracked joints of a movable person smoothed over time first (a Gaussian of this
    # standard deviation, s; 0: as given, the default, for captures and finished clips): a body
    # does not shake from frame to frame, and a network's prediction does. The sampling finish
    # sets it (``sampling.projection.FINISH_SMOOTHING_S``).
    smoothing_s: float = 0.0
    # How a person who runs steps (None, the default, for captures and finished clips: as one who
    # walks, ``stepping``). A network glides a runner's feet over the floor a few cm up at 2-10 m/s,
    # too fast for a contact (``project``'s ``contact_speed_mps``) and not faster than the body, so
    # not a swing either: the audit sees them bear the body and slide (the ``skate`` flag on 12 of
    # 64 default samples, every one a runner). With ``run_stepping``, in the frames where a person
    # runs (:func:`running_frames`: its pelvis faster than ``run_speed_mps``, smoothed over 0.2 s),
    # a toe lower than ``run_contact_height_m`` is a contact, held on the floor, and the held foot
    # steps by this rule: alternately, without a walk's double support, each step at most
    # ``max_step_frames``. The sampling finish sets it (:data:`RUN_STEPPING`).
    run_stepping: Stepping | None = None
    run_speed_mps: float = 1.5
    run_contact_height_m: float = 0.08


def running_frames(joints: np.ndarray, fps: float, speed_mps: float) -> np.ndarray:
    """Frames ``(P, T)`` in which each person of ``joints`` ``(P, T, 22, 3)`` (m, Y-up) runs: its
    pelvis' horizontal speed, smoothed by a Gaussian of 0.2 s (a stride's bob and a network's
    shake average out), above ``speed_mps``."""
    if joints.shape[1] < 2:
        return np.zeros(joints.shape[:2], dtype=bool)
    speed = np.linalg.norm(np.gradient(joints[:, :, 0][..., [0, 2]], axis=1), axis=-1) * fps
    return gaussian_filter1d(speed, 0.2 * fps, axis=1, mode="nearest") > speed_mps


class BodyPositionsTask(mink.Task):
    """Many bodies' world positions toward targets, as one mink task: error ``(3 B,)`` (m,
    Z-up) and the stacked translational Jacobians ``(3 B, nv)`` (one task object instead of one
    per body: the solve's Python overhead was most of its time). Costs are per body."""

    def __init__(self, bodies: np.ndarray, cost: np.ndarray):
        super().__init__(cost=np.repeat(np.asarray(cost, dtype=float), 3), gain=1.0, lm_damping=0.0)
        self.bodies = np.asarray(bodies, dtype=int)
        self.targets = np.zeros((len(self.bodies), 3))

    def set_costs(self, cost: np.ndarray) -> None:
        self.cost = np.repeat(np.asarray(cost, dtype=float), 3)

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        return (configuration.data.xpos[self.bodies] - self.targets).ravel()

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        model, data = configuration.model, configuration.data
        out = np.empty((3 * len(self.bodies), model.nv))
        for k, body in enumerate(self.bodies):
            mujoco.mj_jacBody(model, data, out[3 * k:3 * k + 3], None, int(body))
        return out


class SeparatingCollisionLimit(mink.CollisionAvoidanceLimit):
    """Collision constraints between geom pairs in displacement form, per solve:
    ``d + delta_d >= d_min + (1 - gain) (d - d_min)`` for every pair within the detection
    distance (``delta_d`` linearised by the pair's contact-normal Jacobian). So a pair may close
    at most ``gain`` of its margin over ``d_min`` in one solve, and a pair already closer than
    ``d_min`` (a clip that starts inside the other person or the floor) must open by ``gain``
    of its violation, at most ``push_speed_mps`` x ``dt``. mink's own limit bounds the approach by
    ``gain (d - d_min) / dt``, a velocity, which at a frame rate's dt allows metres per step, and
    never pushes a violating pair back out; the pairs, broadphase and Jacobians are mink's."""

    push_speed_mps: float = 1.0

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        model, data = self.model, configuration.data
        rows, bounds = [], []
        if self.broadphase and self.max_num_contacts >= self.broadphase_min_pairs:
            candidates = self._broadphase_survivors(data)
        else:
            candidates = range(self.max_num_contacts)
        for index in candidates:
            g1, g2 = self.geom_id_pairs[index]
            dist = mujoco.mj_geomDistance(model, data, g1, g2, self.collision_detection_distance, self._fromto)
            if abs(dist - self.collision_detection_distance) < 1e-12:
                continue  # farther than the detection distance
            normal_row = compute_contact_normal_jacobian(model, data, g1, g2, self._fromto, self._normal,
                                                         self._jac1, self._jac2)
            # mink's row is the distance's rate with the sign of the fromto direction; flip it so
            # that ``row @ dq`` is the change of the distance either side of contact.
            change = normal_row if dist >= 0 else -normal_row
            rows.append(-change)
            # A pair already too close opens by gain of its violation, but by no more than
            # ``push_speed_mps`` allows in this solve: a deep overlap that appears from one frame
            # to the next is resolved over frames, not by throwing a body across the room.
            bound = self.gain * (dist - self.minimum_distance_from_collisions)
            bounds.append(max(bound, -self.push_speed_mps * dt))
        if not rows:
            return Constraint()
        return Constraint(G=np.array(rows), h=np.array(bounds))


class FootSpeedLimit(mink.Limit):
    """Foot bodies that move at most a given distance per frame (m): from where the previous frame
    left each (:meth:`begin_frame`), the body's travel over the frame's solves stays within a ball
    of its radius, linearised by its translational Jacobian.

    A ball is not a linear constraint; per solve it is the 14-face polytope of the 6 axis and 8
    diagonal directions with its faces at the radius (its corners reach 1.24 times it), cut by a
    face at the radius across each direction the body has travelled in this frame's earlier
    solves (cutting planes: one face, the latest direction only, let a body pulled back along it
    swing out toward another corner, 16 % outside after 6 solves). So the first solve of a frame
    may overshoot in a corner direction by up to 24 % and the next ones bring the body back to the
    ball's surface (the solve iterates while a body is more than 2 % outside, :meth:`exceeded`);
    faces set inside the ball instead (at 1 / 1.24 of the radius) slowed a walk's own swings by a
    fifth. The pull-back is at most one radius; in a relaxed solve (one that must succeed) a bound
    already used up only stops the body (never below 0): not moving always satisfies it, so the
    limit never makes a solve infeasible.

    ``bound_m`` is what a body must not exceed: the polytope's radius is that bound less the
    ``SLACK`` at which the iteration stops bringing bodies back, so a solve that converges keeps
    every body within its bound (with the radius at the bound, 7 of 64 finished samples had a
    foot 1-1.5 % faster than their reference)."""

    SLACK = 0.02  # how far (a fraction of the radius) a body may end outside: see :meth:`exceeded`

    _DIRECTIONS = np.array([v for v in np.ndindex(3, 3, 3) if sum(abs(np.array(v) - 1)) in (1, 3)], dtype=float) - 1
    _DIRECTIONS /= np.linalg.norm(_DIRECTIONS, axis=1, keepdims=True)

    def __init__(self, model: mujoco.MjModel, bodies: list[int], bound_m: list[float]):
        self.model = model
        self.bodies = np.asarray(bodies, dtype=int)
        # (B,) m per frame
        self.radius = np.asarray(bound_m, dtype=float).reshape(len(self.bodies)) / (1.0 + self.SLACK)
        self.start: np.ndarray | None = None
        self.cuts: list[list[np.ndarray]] = []  # per body, the directions travelled this frame
        self.relaxed = False
        self._jac = np.empty((3, model.nv))

    def begin_frame(self, configuration: mink.Configuration) -> None:
        """The frame's travel counts from where ``configuration`` has the bodies now."""
        self.start = configuration.data.xpos[self.bodies].copy()
        self.cuts = [[] for _ in self.bodies]

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        if self.start is None or not len(self.bodies):
            return Constraint()
        data = configuration.data
        rows, bounds = [], []
        for k, body in enumerate(self.bodies):
            travelled = data.xpos[body] - self.start[k]
            length = float(np.linalg.norm(travelled))
            if length > 0.5 * self.radius[k]:  # near the surface: cut the polytope across this way
                self.cuts[k].append(travelled / length)
            faces = np.vstack([self._DIRECTIONS, *self.cuts[k]]) if self.cuts[k] else self._DIRECTIONS
            mujoco.mj_jacBody(self.model, data, self._jac, None, int(body))
            rows.append(faces @ self._jac)
            bounds.append(np.maximum(self.radius[k] - faces @ travelled, 0.0 if self.relaxed else -self.radius[k]))
        return Constraint(G=np.concatenate(rows), h=np.concatenate(bounds))

    def exceeded(self, configuration: mink.Configuration) -> bool:
        """Whether a body has travelled more than its radius (and ``SLACK`` of it: its bound) this frame."""
        if self.start is None or not len(self.bodies):
            return False
        travelled = np.linalg.norm(configuration.data.xpos[self.bodies] - self.start, axis=1)
        return bool((travelled > self.radius * (1.0 + self.SLACK)).any())


class RootTravelLimit:
    """Each movable person's root (its free joint) within a box per frame: its position may move
    from where the previous frame left it by at most ``bound`` (m, per world axis; set per frame
    by :meth:`begin_frame`), and it may turn by at most ``max_turn_rad_s`` x ``dt`` per solve.

    With ``max_accel_m`` (m per frame per frame, per axis) the frame's travel also stays within
    that of the previous frame's travel, both ways: a root gains and loses speed at most that
    fast, so it does not jump with a clip that jumps (where the two boxes do not meet, the
    travel of the acceleration box nearest the clip's). Such a box need not hold 0:
    where it leaves the QP no solution, :meth:`loosen` lets the root stand still again.

    A frame takes several solves: the box is on the frame's whole travel (what is left of it in
    each solve); without the acceleration box (or loosened) never below zero, so not moving at
    all always satisfies it. The free joint's first three velocity dofs are world-frame
    translation (MuJoCo), so the box is exact, and it is one bound per dof (:meth:`bounds`): the
    QP takes it as simple bounds, not as rows."""

    def __init__(self, model: mujoco.MjModel, joints: list[int], max_turn_rad_s: float,
                 max_accel_m: float = np.inf):
        self.qpos = [int(model.jnt_qposadr[j]) for j in joints]
        # the root dofs: 3 translations, then 3 turns per root
        self.dofs = np.array([int(model.jnt_dofadr[j]) + axis for j in joints for axis in range(6)], dtype=int)
        self.max_turn = max_turn_rad_s
        self.max_accel = max_accel_m
        self.start: np.ndarray | None = None
        self.upper = np.full((len(joints), 3), np.inf)  # this frame's travel (m, per axis), at most
        self.lower = -self.upper  # ... and at least
        self.strict = False  # whether the box may exclude standing still (see loosen)

    def _roots(self, configuration: mink.Configuration) -> np.ndarray:
        return np.array([configuration.q[a:a + 3] for a in self.qpos]).reshape(-1, 3)

    def begin_frame(self, configuration: mink.Configuration, bound: np.ndarray) -> None:
        """The roots start the frame where ``configuration`` holds them; ``bound`` ``(R, 3)`` (m)."""
        start = self._roots(configuration)
        bound = np.asarray(bound, dtype=float).reshape(-1, 3)
        self.upper, self.lower, self.strict = bound, -bound, False
        if self.start is not None and np.isfinite(self.max_accel):
            previous = start - self.start  # the previous frame's travel
            upper = np.minimum(bound, previous + self.max_accel)
            lower = np.maximum(-bound, previous - self.max_accel)
            apart = lower > upper
            # the acceleration wins: as near the clip's box as the root can get
            nearest = np.clip(np.clip(previous, -bound, bound), previous - self.max_accel, previous + self.max_accel)
            self.upper, self.lower = np.where(apart, nearest, upper), np.where(apart, nearest, lower)
            self.strict = True
        self.start = start

    def reach(self) -> float:
        """The farthest (m) a root's box lets it travel this frame."""
        if not len(self.qpos):
            return 0.0
        return float(np.linalg.norm(np.maximum(np.abs(self.upper), np.abs(self.lower)), axis=1).max())

    def loosen(self) -> None:
        """This frame's box widened to hold standing still (its QP had no solution)."""
        self.upper, self.lower, self.strict = np.maximum(self.upper, 0.0), np.minimum(self.lower, 0.0), False

    def bounds(self, configuration: mink.Configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The lowest and highest step ``(6 R,)`` of :attr:`dofs` in this solve (m and rad)."""
        travelled = self._roots(configuration) - self.start
        turn = np.full_like(travelled, self.max_turn * dt)
        upper, lower = self.upper - travelled, travelled - self.lower
        if not self.strict:
            upper, lower = np.maximum(upper, 0.0), np.maximum(lower, 0.0)
        return (-np.concatenate([lower, turn], axis=1).ravel(), np.concatenate([upper, turn], axis=1).ravel())


class BoxedQP:
    """One solve's QP as mink builds it from the tasks and the collision limits, reduced to the
    dofs that may move, with the per-dof limits as simple bounds (``daqp``).

    mink's own form holds frozen dofs by equality rows and per-dof limits as two general rows each
    (``VelocityLimit``): with 174 dofs, about 350 rows the dual active-set solver works through
    in every solve. Here the frozen dofs (a held person, the leaf joints) are left out of the
    problem (their step is 0, exactly what the equality rows enforce) and the joint-speed and
    root-travel limits are bounds: the same QP, solved to the same answer (tested against mink's
    form) in a fraction of the time."""

    def __init__(self, nv: int, frozen: list[int], speed_dofs: list[int], max_step: float):
        self.nv = nv
        self.free = np.setdiff1d(np.arange(nv), np.asarray(frozen, dtype=int))
        self.speed = np.full(nv, np.inf)
        self.speed[list(speed_dofs)] = max_step  # rad/s; x dt per solve

    def velocity(self, configuration: mink.Configuration, tasks: list, dt: float, damping: float,
                 collisions: list, roots: RootTravelLimit | None = None) -> np.ndarray:
        """The tangent velocity ``(nv,)`` of this solve; raises ``mink.NoSolutionFound`` where the
        collision rows and the bounds leave no step."""
        problem = mink.build_ik(configuration, tasks, dt, damping=damping, limits=collisions)
        free = self.free
        upper = self.speed * dt
        lower = -upper
        if roots is not None and len(roots.dofs):
            lower[roots.dofs], upper[roots.dofs] = roots.bounds(configuration, dt)
        hessian = problem.P[np.ix_(free, free)]
        rows = problem.G[:, free] if problem.G is not None else np.zeros((0, len(free)))
        row_upper = problem.h if problem.h is not None else np.zeros(0)
        bupper = np.minimum(np.concatenate([upper[free], row_upper]), 1e30)
        blower = np.maximum(np.concatenate([lower[free], np.full(len(row_upper), -np.inf)]), -1e30)
        step, _, exitflag, _ = daqp.solve(hessian, problem.q[free], np.ascontiguousarray(rows), bupper, blower,
                                          np.zeros(len(bupper), dtype=np.intc))
        if exitflag <= 0:
            raise mink.NoSolutionFound("daqp")
        velocity = np.zeros(self.nv)
        velocity[free] = step / dt
        return velocity


@dataclass
class RigidResult:
    joints: np.ndarray  # (P, T, 22, 3), Y-up, m
    planted: np.ndarray  # (P, T, 2) the toe pins used
    qpos: np.ndarray  # (T, nq)
    relaxed: np.ndarray  # (T,) frames solved without the collision limits (theirs had no solution)
    # What a later solve of the same clip needs to take this one up at a frame (``solve``'s
    # ``resume``): the contacts and toe hold heights it used, the pins' state at each frame's start.
    contact: np.ndarray | None = field(default=None, repr=False)  # (P, T, 2), gaps closed
    hold_height: np.ndarray | None = field(default=None, repr=False)  # (P, T, 2), m
    pins: list | None = field(default=None, repr=False)  # (T,) FootPins


def foot_speed_cap_mps(person_joints: np.ndarray, fps: float, params: RigidParams, floor: bool = True) -> float:
    """The fastest (m/s) the rigid solve lets a foot joint of a person with joints
    ``person_joints`` ``(T, 22, 3)`` (m) at ``fps`` move from frame to frame: the person's own
    fastest foot in the clip, at most ``max_foot_speed_mps`` and, with ``floor``, at least
    ``min_foot_speed_mps`` (see :class:`RigidParams`)."""
    fastest = fastest_foot_mps(person_joints[None], fps) if len(person_joints) > 1 else 0.0
    return float(np.clip(fastest, params.min_foot_speed_mps if floor else 0.0, params.max_foot_speed_mps))


def _geom_names(scene: Scene, person: int, hands: bool) -> list[str]:
    names = [n for g, n in enumerate(scene.geom_names) if scene.geom_person[g] == person]
    return names if hands else [n for n in names if n[2:] not in HAND_SEGMENTS]


def _joint_dofs(scene: Scene, name: str) -> list[int]:
    joint = scene.model.joint(name)
    start = int(scene.model.jnt_dofadr[joint.id])
    return list(range(start, start + _DOF_WIDTH[int(scene.model.jnt_type[joint.id])]))


def _person_joints(scene: Scene, person: int) -> list[int]:
    return [j for j in range(scene.model.njnt) if scene.model.joint(j).name.startswith(PREFIXES[person])]


def _person_dofs(scene: Scene, person: int) -> list[int]:
    return [d for j in _person_joints(scene, person) for d in _joint_dofs(scene, scene.model.joint(j).name)]


def _copy_person_qpos(scene: Scene, person: int, source: np.ndarray, into: np.ndarray) -> None:
    for j in _person_joints(scene, person):
        start = scene.model.jnt_qposadr[j]
        width = _QPOS_WIDTH[int(scene.model.jnt_type[j])]
        into[start:start + width] = source[start:start + width]


def _violated(collisions: list[SeparatingCollisionLimit], configuration: mink.Configuration) -> bool:
    """Whether a collision pair is still closer than its minimum distance by more than 0.5 mm."""
    fromto = np.empty(6)
    for limit in collisions:
        for g1, g2 in (limit.geom_id_pairs[i] for i in limit._broadphase_survivors(configuration.data)):
            dist = mujoco.mj_geomDistance(limit.model, configuration.data, g1, g2, 0.0, fromto)
            if dist < limit.minimum_distance_from_collisions - 5e-4:
                return True
    return False


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of quaternions ``(..., 4)`` (w, x, y, z)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def continuous_twist(quat: np.ndarray, axes: np.ndarray, max_twist_rad: float = np.inf) -> np.ndarray:
    """Orientations ``(T, K, 4)`` (w, x, y, z) of K bodies with their twist about a body-frame
    axis ``axes`` ``(K, 3)`` (an ankle's, toward its toe) made continuous: each frame follows the
    input's change in full but for its twist about that axis, which is taken modulo half a turn
    (the smaller of the two) and at most ``max_twist_rad`` per frame.

    Positions cannot tell a foot's twist about its own ankle-toe line; the retargeting's
    minimal rotation decides it, and where the foot's direction passes opposite its rest
    direction that decision flips by half a turn, in one frame or over two (seen on a sampled walk:
    the ankle target turned 178 degrees about the foot's axis in one frame, and the solve's
    orientation task swung the whole leg 0.75 m out and back; elsewhere 78 then 86 degrees).
    Any twist puts the ankle and toe where they are."""
    axes = np.asarray(axes, dtype=float)
    axes = axes / np.linalg.norm(axes, axis=-1, keepdims=True)
    quat = np.asarray(quat, dtype=float)
    out = quat.copy()
    for t in range(1, len(out)):
        change = _quat_mul(_conj(out[t - 1]), quat[t])  # in the body frame
        along = (change[:, 1:] * axes).sum(-1)
        angle = 2.0 * np.arctan2(along, change[:, 0])
        twist = np.concatenate([np.cos(angle / 2)[:, None], np.sin(angle / 2)[:, None] * axes], -1)
        swing = _quat_mul(change, _conj(twist))
        kept = np.clip((angle + np.pi / 2) % np.pi - np.pi / 2, -max_twist_rad, max_twist_rad)
        kept_twist = np.concatenate([np.cos(kept / 2)[:, None], np.sin(kept / 2)[:, None] * axes], -1)
        turned = _quat_mul(out[t - 1], _quat_mul(swing, kept_twist))
        # renormalised: the norm's rounding error would square from frame to frame (the change is
        # taken relative to the previous output)
        out[t] = turned / np.linalg.norm(turned, axis=-1, keepdims=True)
    return out


def _body_poses(scene: Scene, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo body positions ``(T, nbody, 3)`` (Z-up) and orientations ``(T, nbody, 4)`` (w, x, y, z)
    of a ``qpos`` sequence, by ``mj_kinematics`` alone."""
    xpos = np.empty((qpos.shape[0], scene.model.nbody, 3))
    xquat = np.empty((qpos.shape[0], scene.model.nbody, 4))
    for t, q in enumerate(qpos):
        scene.data.qpos[:] = q
        mujoco.mj_kinematics(scene.model, scene.data)
        xpos[t], xquat[t] = scene.data.xpos, scene.data.xquat
    return xpos, xquat


def ankle_orientations(scene: Scene, qpos: np.ndarray, fps: float, params: RigidParams) -> np.ndarray:
    """The ankle bodies' world orientations ``(T, 2 P, 4)`` (w, x, y, z; Z-up) of a ``qpos``
    sequence, the twist about each foot's axis kept continuous (``foot_twist_rad_s``): what
    :func:`solve` holds the ankles at. Of the clip's retargeted angles by default; of the audit's
    retargeting of a solved clip's joints where the audit places the heel otherwise (the heel sits
    off the ankle-toe line; ``solve``'s ``ankle_quat``, :func:`.project.project`)."""
    persons = scene.persons
    ankle_bodies = [scene.joint_body[p, a] for p in range(persons) for a in ANKLES]
    toe_offsets = scene.model.body_pos[[scene.joint_body[p, toe] for p in range(persons) for toe in TOES]]
    return continuous_twist(_body_poses(scene, qpos)[1][:, ankle_bodies], toe_offsets, params.foot_twist_rad_s / fps)


def smoothed(joints: np.ndarray, fps: float, sigma_s: float, movable: tuple[bool, ...]) -> np.ndarray:
    """``joints`` ``(P, T, 22, 3)`` with each movable person's trajectories smoothed over time by a
    Gaussian of ``sigma_s`` seconds at ``fps`` (the ends held as they are: ``nearest``); the others,
    and everything when ``sigma_s`` is 0, as given."""
    if sigma_s <= 0 or joints.shape[1] < 2:
        return joints
    out = np.array(joints, dtype=np.float64, copy=True)
    for p, free in enumerate(movable):
        if free:
            out[p] = gaussian_filter1d(out[p], sigma_s * fps, axis=0, mode="nearest")
    return out


def rest_attach(scene: Scene, person_joints: np.ndarray, person: int) -> dict[int, np.ndarray]:
    """One rotation per helper joint of ``person`` (``HELPER_CHILDREN``; quaternions ``(4,)``
    w, x, y, z, MuJoCo's frame) that holds the branching bodies' children at the clip's own
    median directions (``person_joints`` ``(T, 22, 3)``, m, Y-up), chosen so that the audit's
    retargeting of any pose with these rotations gives them back with the same body orientation.

    The retargeting fits a branching body's orientation to its children's directions (Kabsch) and
    puts each child exactly by a minimal rotation: directions ``e_c`` whose Kabsch fit to the rest
    directions is the identity, with minimal rotations from the rest offsets onto them, are a fixed
    point of that (the clip's median directions, turned by the inverse of their own fit)."""
    offsets = scene.offsets[person]
    _, attach = inverse_kinematics(person_joints, offsets, exact_children=True)
    out: dict[int, np.ndarray] = {}
    for parent in ATTACHED_PARENTS:
        kids = list(CHILDREN[parent])
        rest = offsets[kids] / np.linalg.norm(offsets[kids], axis=-1, keepdims=True)
        seen = np.einsum("tkij,kj->tki", attach[:, kids], rest)  # the children's directions in the body
        median = np.median(seen, axis=0)
        median /= np.linalg.norm(median, axis=-1, keepdims=True)
        directions = median @ kabsch(rest, median)  # = fit^T d per row: their own fit is the identity
        rotations = minimal_rotation(rest, directions)
        quats = matrix_to_quaternion(rotations_to_zup(rotations))
        out.update({c: q for c, q in zip(kids, quats)})
    return out


def solve(scene: Scene, joints: np.ndarray, fps: float, contact: np.ndarray, movable: tuple[bool, ...],
          params: RigidParams = RigidParams(), speed_reference: np.ndarray | None = None,
          hold_height: np.ndarray | None = None, resume: RigidResult | None = None,
          pelvis_weight: np.ndarray | None = None, ankle_quat: np.ndarray | None = None,
          resume_from: int | None = None) -> RigidResult:
    """The rigid projection of ``joints`` ``(P, T, 22, 3)`` (m, Y-up) at ``fps`` in ``scene``;
    ``contact`` ``(P, T, 2)`` are the toe contacts to keep planted (see the module docstring);
    with ``params.run_stepping``, a running person's toes under ``run_contact_height_m`` are
    contacts too, held on the floor.
    A frame whose QP has no solution (a body pushed out of another faster than its joint speeds
    allow, against a held person or the floor) is solved without the collision limits; such frames
    are ``relaxed`` (the others always have one: standing still meets every remaining limit).
    ``speed_reference`` ``(P, T, 22, 3)``: the clip whose fastest feet bound the solved feet'
    speed (:func:`foot_speed_cap_mps`), each person's exactly (the sampling finish passes the
    sample as it would have been without projection: its feet must not pop beyond it); by
    default ``joints`` themselves, with ``min_foot_speed_mps`` as the least bound (a step needs it).
    ``hold_height`` ``(P, T, 2)`` (m over the floor; NaN: the clip's own): where a contact's toe
    is held instead of at the clip's toe height (:func:`.project.project`'s settling pass).
    ``resume``: an earlier solve of the same clip with the same parameters, whose frames before
    the first one where the contacts or hold heights differ are taken as they are (the solve is
    causal: those frames would come out the same), and the solve goes on from there.
    ``pelvis_weight`` ``(P, T)`` (1: as the other joints): how many times harder each person's
    pelvis is held to the clip's over the floor (its two horizontal rows), per frame: a control
    that places persons (the sampling finish of an approach) wins over the pins that would hold
    a person back; its feet step after it.
    ``ankle_quat`` ``(T, 2 P, 4)`` (w, x, y, z; Z-up world): where the ankle bodies' orientation
    is held instead of the clip's own (:func:`ankle_orientations` of the audit's retargeting of an earlier solve: see
    :func:`.project.project`). ``resume_from``: with ``resume``, solve again from this frame at
    the latest."""
    persons, frames = joints.shape[:2]
    contact = np.asarray(contact, dtype=bool)
    floor = speed_reference is None
    speed_reference = joints if speed_reference is None else speed_reference
    # A held toe stays at the clip's own toe height: smoothing lifts a planted toe toward its
    # swings (on 32 sampled predictions, float flags 0 -> 4 of 32 where the smoothed height was held).
    toe_height = np.maximum(to_zup(joints[:, :, list(TOES)])[..., 2], 0.0)  # (P, T, 2)
    running = np.zeros((persons, frames), dtype=bool)
    if params.run_stepping is not None:
        # A runner's low toe is a contact, held on the floor (the scene's, y = 0): the network's
        # glide a few cm up held there would leave the runner floating between its steps.
        running = running_frames(joints, fps, params.run_speed_mps) & np.asarray(movable, dtype=bool)[:, None]
        low = running[..., None] & (joints[:, :, list(TOES), 1] < params.run_contact_height_m)
        toe_height = np.where(low & ~contact, 0.0, toe_height)
        contact = contact | low
    if hold_height is not None:
        toe_height = np.where(np.isnan(hold_height), toe_height, hold_height)
    joints = smoothed(joints, fps, params.smoothing_s, movable)
    model = scene.model
    target_q = retarget(scene, joints)
    # The helper joints at the branching bodies (pelvis, spine3) are held at one rotation per
    # person: the trunk capsules on those bodies (hips, belly, shoulders, upper chest) are then
    # placed by the joints alone, as the audit's retargeting of the solved joints places them.
    # Left free, they let a body turn its trunk geoms away from a collision that the audit then
    # sees (7.7 cm on the real handshake's hips).
    for p in range(persons):
        if movable[p]:
            for c, quat in rest_attach(scene, joints[p], p).items():
                a = scene.attach_qpos[p, c]
                target_q[:, a:a + 4] = quat
    targets = to_zup(joints)  # (P, T, 22, 3)
    contact = fill_gaps(contact, params.contact_gap_frames)
    pinning = FootPins(persons, params.catch_up_mps, fps, stepping=params.stepping)
    planted = np.zeros((persons, frames, 2), dtype=bool)
    pin_states: list = []

    configuration = mink.Configuration(model)
    configuration.update(target_q[0])
    start = 0
    if resume is not None:
        if resume.contact is None or resume.contact.shape != contact.shape or resume.qpos.shape != target_q.shape:
            raise IntergenPhysError(f"resume: not a solve of this clip ({persons} person(s), {frames} frames)")
        differs = ((contact != resume.contact) | (toe_height != resume.hold_height)).any(axis=(0, 2))
        start = int(differs.argmax()) if differs.any() else frames
        if resume_from is not None:
            start = min(start, max(int(resume_from), 0))
    # One task: every SMPL joint body of each person (tracking), then each toe again (the pins).
    toe_bodies = [scene.joint_body[p, toe] for p in range(persons) for toe in TOES]
    bodies = np.concatenate([scene.joint_body[:persons].ravel(), toe_bodies])
    per_joint = np.full(NUM_JOINTS, params.track_cost)
    per_joint[list(FOREARM_JOINTS)] = params.forearm_cost
    costs = np.concatenate([np.tile(per_joint, persons), np.zeros(len(toe_bodies))])
    positions = BodyPositionsTask(bodies, costs)
    posture = mink.PostureTask(model, cost=params.posture_cost)
    # The feet's twist about the ankle-toe line and the leaf joints (toes, wrists, head) are not
    # seen by positions, but the heel and the head sphere sit off those lines: hold them as the
    # audit's retargeting derives them from the joints, or the audit would see other geoms.
    ankles = [mink.FrameTask(f"{PREFIXES[p]}{JOINT_NAMES[a]}", "body", position_cost=0.0,
                             orientation_cost=params.foot_orientation_cost) for p in range(persons) for a in ANKLES]
    tasks = [positions, posture, *ankles]
    leaves = [d for p in range(persons) for j in LEAVES for d in _joint_dofs(scene, f"{PREFIXES[p]}{JOINT_NAMES[j]}")]

    # The floor rows only for the persons the solve moves: a held person is where the clip has it,
    # and a held heel a few mm under the floor would leave every frame's QP without a solution
    # (then solved without any collision limit: the other person could walk into it).
    collisions = [SeparatingCollisionLimit(
        model, [(_geom_names(scene, p, hands=True), ["floor"]) for p in range(persons) if movable[p]],
        minimum_distance_from_collisions=-params.floor_tolerance_m,
        collision_detection_distance=params.collision_detection_m)]
    if persons == 2:
        collisions.append(SeparatingCollisionLimit(
            model, [(_geom_names(scene, 0, hands=False), _geom_names(scene, 1, hands=False))],
            minimum_distance_from_collisions=-params.penetration_tolerance_m,
            collision_detection_distance=params.collision_detection_m))
    for limit in collisions:
        limit.push_speed_mps = params.push_speed_mps
    balls = [d for j in range(model.njnt) if int(model.jnt_type[j]) == 1
             for d in _joint_dofs(scene, model.joint(j).name)]
    movers = [p for p in range(persons) if movable[p]]
    roots = [j for p in movers for j in _person_joints(scene, p) if int(model.jnt_type[j]) == 0]
    root_limit = RootTravelLimit(model, roots, params.max_joint_speed_rad_s, params.max_root_accel_mps2 / fps**2)
    # The clip's own pelvis travel per frame (m, per axis): what the root may travel, plus the catch-up.
    pelvis_travel = np.abs(np.diff(targets[movers, :, 0], axis=1, prepend=targets[movers, :1, 0]))
    frozen = [d for p in range(persons) if not movable[p] for d in _person_dofs(scene, p)]
    attached = [d for p in movers for c in HELPER_CHILDREN
                for d in _joint_dofs(scene, f"{PREFIXES[p]}{JOINT_NAMES[c]}_attach")]
    limited = movers if params.limit_foot_speed else []
    feet = FootSpeedLimit(model, [scene.joint_body[p, j] for p in limited for j in FOOT_JOINTS],
                          [foot_speed_cap_mps(speed_reference[p], fps, params, floor) / fps  # m per frame
                           for p in limited for _ in FOOT_JOINTS])
    limits: list = [*collisions, feet]
    qp = BoxedQP(model.nv, sorted(set(frozen) | set(leaves) | set(attached)), balls, params.max_joint_speed_rad_s)

    if ankle_quat is None:
        ankle_quat = ankle_orientations(scene, target_q, fps, params)

    dt = 1.0 / (fps * params.iterations_per_frame)
    out_q = np.empty_like(target_q)
    relaxed = np.zeros(frames, dtype=bool)
    if start:  # take the earlier solve's frames up to ``start`` and its state there
        out_q[:start], relaxed[:start], planted[:, :start] = resume.qpos[:start], resume.relaxed[:start], \
            resume.planted[:, :start]
        pin_states = list(resume.pins[:start])
        if start < frames:
            pinning = copy.deepcopy(resume.pins[start])
            # the roots' previous frame start (the acceleration box), then this frame's start
            configuration.update(out_q[start - 2] if start >= 2 else target_q[0])
            root_limit.start = root_limit._roots(configuration)
            configuration.update(out_q[start - 1])
    for t in range(start, frames):
        pin_states.append(copy.deepcopy(pinning))
        positions.targets[:persons * NUM_JOINTS] = targets[:, t].reshape(-1, 3)
        for p in range(persons):
            clip_toes = targets[p, t, list(TOES)]
            # held over the floor where the solved toe is, at the clip's height (or ``hold_height``)
            hold_at = np.array([[*configuration.data.xpos[scene.joint_body[p, toe]][:2], toe_height[p, t, k]]
                                for k, toe in enumerate(TOES)])
            in_contact = contact[p, t] & movable[p]
            rule = params.run_stepping if running[p, t] else None  # None: the walk's (``params.stepping``)
            for side, pin in enumerate(pinning.frame(p, in_contact, clip_toes, hold_at, stepping=rule)):
                planted[p, t, side] = pin.weight > 0
                slot = persons * NUM_JOINTS + 2 * p + side
                positions.targets[slot] = pin.where
                if pin.lift > 0:  # a swing: the toe at least this high over the floor
                    positions.targets[slot, 2] = max(pin.where[2], pin.lift)
                elif pin.on_floor:  # it bears the person while the other foot steps
                    positions.targets[slot, 2] = 0.0
                costs[slot] = params.planted_cost * pin.weight
        positions.set_costs(costs)
        if pelvis_weight is not None:
            for p in range(persons):  # the pelvis' x and y rows (Z-up)
                positions.cost[3 * p * NUM_JOINTS:3 * p * NUM_JOINTS + 2] *= pelvis_weight[p, t]
        posture.set_target(target_q[t])
        for k, task in enumerate(ankles):
            task.set_target(mink.SE3.from_rotation(mink.SO3(ankle_quat[t, k])))
        root_limit.begin_frame(configuration, pelvis_travel[:, t] + params.root_catch_up_mps / fps)
        # A box that carries a root on may carry a body farther than the detection distance in
        # one frame: the collision rows then look as far as it may go.
        carried = min(root_limit.reach(), 0.5) if root_limit.strict else 0.0
        for limit in collisions:
            limit.collision_detection_distance = params.collision_detection_m + carried
        if t:  # the first frame starts where the clip has it
            feet.begin_frame(configuration)
        if frozen:  # the held person is where the clip has it, exactly
            q = configuration.q.copy()
            for p in range(persons):
                if not movable[p]:
                    _copy_person_qpos(scene, p, target_q[t], q)
            configuration.update(q)
        for k in range(params.max_iterations_per_frame):
            velocity = None
            while velocity is None:
                try:
                    velocity = qp.velocity(configuration, tasks, dt, params.damping, limits, root_limit)
                except mink.NoSolutionFound:
                    if not root_limit.strict:
                        break
                    root_limit.loosen()  # first let the roots stand still again
            if velocity is None:
                relaxed[t] = True
                feet.relaxed = True
                velocity = qp.velocity(configuration, tasks, dt, params.damping, [feet], root_limit)
                feet.relaxed = False
            configuration.integrate_inplace(velocity, dt)
            # At least the planned iterations; more (up to the maximum) while a collision
            # constraint still moves the bodies (the linearised constraints converge in steps).
            if (k + 1 >= params.iterations_per_frame and not _violated(collisions, configuration)
                    and not feet.exceeded(configuration)):
                break
        out_q[t] = configuration.q
    out = joints_from_bodies(scene, _body_poses(scene, out_q)[0])
    return RigidResult(out, planted, out_q, relaxed, contact, toe_height, pin_states)

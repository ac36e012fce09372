"""Physics-projected sampling: when to project and how strongly (:class:`Projection`).

The hook that projects the predicted clean motion inside the sampling loop is
:class:`intergen_phys.sampling.physics_hook.ProjectionHook`; this module is torch-free, so the
command line checks a schedule before anything heavy loads.

Schedules (``--project`` on the command line), with ``steps`` DDIM steps counted 1 (first) .. steps (last):

* ``none`` - no projection;
* ``endK`` - the last K steps (PhysDiff's best schedule projected its last 4: ``end4``);
* ``everyN`` - every N-th step (N, 2N, ...; the last step when N divides ``steps``);
* ``steps:A,B,C`` - the listed steps.

The *finish* (``--finish``): the last scheduled step ends with the rigid solve
(:mod:`intergen_phys.physics.rigid`) after the step's own strength, so the sample leaves the
loop with one set of bone lengths per person; the earlier steps keep the strength alone (the
kinematic strength grounds and unpins what the model predicts; the rigid solve keeps its bones).
``none`` leaves the finish out (the projection as it was before there was one); with
``--strength rigid`` every step is the rigid solve already. The finish tracks the step's joints
smoothed over time (``Projection.finish_smoothing_s``, default :data:`FINISH_SMOOTHING_S`;
``RigidParams.smoothing_s``) and bounds how fast each root gains or loses speed
(``finish_root_accel_mps2``, :data:`FINISH_ROOT_ACCEL_MPS2`; ``RigidParams.max_root_accel_mps2``):
the network's prediction shakes and jumps from frame to frame where no body does. It also
damps its solve more than a capture's projection (``finish_damping``, :data:`FINISH_DAMPING`;
``RigidParams.damping``), solves again where the audit sees a foot slide under a standing person
where no contact pinned it (``finish_settles``, :data:`FINISH_SETTLES`; ``RigidParams.settle_sliding_stances``),
lets a person who runs step in a run's rhythm (``finish_runs``, :data:`FINISH_RUN_STEPPING`;
``RigidParams.run_stepping``), and bounds its feet by the sample as it would have been without
projection (the loop runs that chain beside it: :mod:`.loop`).

A control that places persons by their pelvises (an approach) is kept by the finish: over the
control's frames, ramped in over its ramp, the pelvises are held
:data:`FINISH_PLACED_PELVIS_WEIGHT` times harder over the floor (``project_step``'s
``placement``), and the persons' feet step by :data:`FINISH_PLACED_STEPPING`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

import numpy as np

from intergen_phys.errors import ParameterError
from intergen_phys.physics.pins import Stepping
from intergen_phys.physics.project import ProjectionParams, project
from intergen_phys.physics.rigid import RUN_STEPPING, foot_speed_cap_mps

DEFAULT_SCHEDULE = "end4"
#: What the last scheduled step ends with: ``rigid`` (the rigid solve) or ``none``.
FINISHES = ("rigid", "none")
DEFAULT_FINISH = "rigid"
#: The finish's temporal smoothing of what it tracks (s, a Gaussian's standard deviation): 1.5
#: frames at 30 fps. The demo model's predictions have a median joint acceleration per speed 2.6x
#: the jitter flag's real-capture threshold and pelvis accelerations 3.4x the teleport flag's. On 64
#: captured last-step predictions (the finish alone, its feet bounded by the unprojected samples)
#: the jitter flag fell on 15 of them at 1 frame, 6 at 1.25 (a teleport flag too), 2 at 1.5 and 1
#: at 2 frames (float 2 -> 4 and slide 9 -> 12 there); at 1.5 frames a 2 Hz step's swing keeps
#: 82 % of its height (92 % at one frame), and glide flags fell 3 -> 1 (see the README).
FINISH_SMOOTHING_S = 1.5 / 30.0
#: The finish's bound on how fast a root gains or loses speed (m/s^2, per axis): the pelvis of real
#: capture at 30 fps stays within about 3.5 g, and the flag's threshold is 49.6 m/s^2; smoothing
#: alone left pelvis jumps in 14 of 32 predictions, 30 m/s^2 in 8, 20 m/s^2 in none.
FINISH_ROOT_ACCEL_MPS2 = 20.0
#: The finish's damping of its differential IK (``RigidParams.damping``, whose default, 0.1, serves
#: captures and finished clips: less damping tracks them closer). On 64 captured last-step
#: predictions the finish at 0.1 put 4 samples on the hover flag against 1 at 0.3, 3 on float
#: against 2, and Phys-Err 15.6 against 15.2 mm: a network's prediction is tracked less closely.
FINISH_DAMPING = 0.3
#: Whether the finish solves again where the audit sees a foot slide under a standing person in
#: frames no contact pinned (``RigidParams.settle_sliding_stances``): a network's toe held a few cm
#: up or moved by its noise is released by the pins, and the foot drifts under a standing body
#: (slide flags on 9 of the 64 default samples without it; see the README).
FINISH_SETTLES = True
#: Whether the finish lets a person who runs step in a run's rhythm (``RigidParams.run_stepping``):
#: a network glides a runner's feet over the floor (skate flags on 12 of the 64 default samples
#: without it, 1 with it; see the README).
FINISH_RUNS = True
#: Whether the finish solves again where the audit sees a foot under the floor that the solve kept
#: on it (``RigidParams.audit_feet``): the audit re-derives a foot's twist from the joints. On the
#: 64 default samples (``scripts/eval_projection.py --seeds 8``): ground penetration flags 3 -> 0
#: of 64, Phys-Err 12.9 -> 9.1 mm, at about a tenth more wall time than plain (README).
FINISH_AUDIT_FEET = True
#: How a person who runs steps in the finish (with ``finish_runs``): :data:`.rigid.RUN_STEPPING`.
FINISH_RUN_STEPPING = RUN_STEPPING
#: How many times harder the finish holds a pelvis that a control places (an approach's frames)
#: over the floor than the other joints (``rigid.solve``'s ``pelvis_weight``). On the 32 approach
#: samples of ``scripts/eval_interaction.py`` (the finish's inputs captured, the finish replayed):
#: with the pins alone the approach distance was missed by 7.2 cm on average, at 30 by 0.7 cm,
#: at 100 by 0.6 cm with more float (README).
FINISH_PLACED_PELVIS_WEIGHT = 30.0
#: How the feet of a person whom a control places step in the finish: the walk's rule
#: (:class:`.pins.Stepping`) with one frame of double support, steps of at most 6 frames, up to
#: 4 m/s: an approach slides a person up to 0.4 m in a frame where the network's prediction jumps,
#: and with the walk's three frames of support and 2.5 m/s a person held back by its own pins sank
#: to a crouch (pelvis 0.9 -> 0.2 m over the floor, one of the 32).
FINISH_PLACED_STEPPING = Stepping(support_frames=1, max_step_frames=6, max_speed_mps=4.0)


@dataclass(frozen=True)
class Projection:
    """Physics projection during sampling: a ``schedule`` (``none``, ``endK``, ``everyN``,
    ``steps:A,B``; see the module docstring), the projection's parameters and the ``finish`` of
    the last scheduled step (:data:`FINISHES`)."""

    schedule: str = DEFAULT_SCHEDULE
    params: ProjectionParams = field(default_factory=ProjectionParams)
    finish: str = DEFAULT_FINISH
    finish_smoothing_s: float = FINISH_SMOOTHING_S
    finish_root_accel_mps2: float = FINISH_ROOT_ACCEL_MPS2
    finish_damping: float = FINISH_DAMPING
    finish_settles: bool = FINISH_SETTLES
    finish_runs: bool = FINISH_RUNS
    finish_audit_feet: bool = FINISH_AUDIT_FEET

    def __post_init__(self) -> None:
        if self.finish not in FINISHES:
            raise ParameterError("finish", f"{self.finish!r}: use {' or '.join(FINISHES)}")
        if not (np.isfinite(self.finish_smoothing_s) and self.finish_smoothing_s >= 0):
            raise ParameterError("finish_smoothing_s", f"must be 0 or more seconds, got {self.finish_smoothing_s!r}")
        if not self.finish_root_accel_mps2 > 0:  # inf: no bound
            raise ParameterError("finish_root_accel_mps2", f"must be more than 0 m/s^2 (inf: no bound), "
                                 f"got {self.finish_root_accel_mps2!r}")
        if not (np.isfinite(self.finish_damping) and self.finish_damping > 0):
            raise ParameterError("finish_damping", f"must be a finite number above 0, got {self.finish_damping!r}")
        for name in ("finish_settles", "finish_runs", "finish_audit_feet"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(name, f"must be True or False, got {getattr(self, name)!r}")

    @property
    def finishes_rigid(self) -> bool:
        """Whether the last scheduled step adds the rigid solve (not when every step is rigid)."""
        return self.finish == "rigid" and self.params.strength != "rigid"

    @property
    def finish_params(self) -> ProjectionParams:
        """The finish's parameters: this projection's, at the rigid strength, tracking the step's
        joints smoothed over ``finish_smoothing_s`` seconds, its roots' acceleration within
        ``finish_root_accel_mps2``, damped by ``finish_damping``, settling the stances the
        audit sees sliding where ``finish_settles``, runners stepping by :data:`FINISH_RUN_STEPPING`
        where ``finish_runs``."""
        return replace(self.params, strength="rigid", rigid=replace(
            self.params.rigid, smoothing_s=self.finish_smoothing_s, max_root_accel_mps2=self.finish_root_accel_mps2,
            damping=self.finish_damping, settle_sliding_stances=self.finish_settles, audit_feet=self.finish_audit_feet,
            run_stepping=FINISH_RUN_STEPPING if self.finish_runs else self.params.rigid.run_stepping))

    @property
    def placed_finish_params(self) -> ProjectionParams:
        """The finish's parameters for a window whose controls place persons: :attr:`finish_params`
        with the feet stepping by :data:`FINISH_PLACED_STEPPING`."""
        finish = self.finish_params
        return replace(finish, rigid=replace(finish.rigid, stepping=FINISH_PLACED_STEPPING))

    @property
    def finish_settings(self) -> dict[str, float | bool]:
        """What ``meta.projection`` records of the finish's own settings."""
        return {"finish_smoothing_s": self.finish_smoothing_s, "finish_root_accel_mps2": self.finish_root_accel_mps2,
                "finish_damping": self.finish_damping, "finish_settles": self.finish_settles,
                "finish_runs": self.finish_runs, "finish_audit_feet": self.finish_audit_feet}

    def step_indices(self, steps: int) -> set[int]:
        """The loop indices ``k`` at which to project, for ``steps`` DDIM steps."""
        return parse_schedule(self.schedule, steps)


def project_step(joints: np.ndarray, fps: float, params: ProjectionParams, contacts: np.ndarray,
                 movable: tuple[bool, ...], finish: ProjectionParams | None = None,
                 unprojected: np.ndarray | None = None, placement: np.ndarray | None = None
                 ) -> tuple[np.ndarray, list[dict]]:
    """One scheduled step's projection of one sample: ``joints`` ``(P, T, 22, 3)`` (m, Y-up) at
    ``params``' strength, then, with ``finish``, the rigid solve on that result with the same toe
    ``contacts`` ``(P, T, 2)`` and held persons, its feet no faster than ``unprojected``'s (the
    same sample without projection, ``(P, T, 22, 3)``; without it, than ``joints``': the
    kinematic strength's releases can be faster). Returns the joints and one diagnostics dict per
    run (the finish's marked ``"finish": true``, with the bound it kept, ``foot_speed_bound_mps``
    per movable person, what gave it, ``foot_speed_reference``, and with a ``placement`` the
    ``placed_pelvis_weight``). ``placement`` ``(P, T)``
    in [0, 1]: where a control places each person by its pelvis (1: over the control's frames;
    ramped in before them), which the finish holds :data:`FINISH_PLACED_PELVIS_WEIGHT` times
    harder there. A job of its own (torch-free, picklable), so a batch's samples can be projected
    in worker processes."""
    result = project(joints, fps, params, contacts=contacts, movable=movable)
    runs = [result.diagnostics]
    if finish is not None:
        reference = joints if unprojected is None else unprojected
        weight = None if placement is None else 1.0 + (FINISH_PLACED_PELVIS_WEIGHT - 1.0) * np.asarray(placement)
        result = project(result.joints, fps, finish, contacts=contacts, movable=movable, speed_reference=reference,
                         pelvis_weight=weight)
        limited = finish.rigid.limit_foot_speed  # without the limit nothing bounds them
        bounds = [round(foot_speed_cap_mps(person, fps, finish.rigid, floor=False), 4) if free and limited else None
                  for person, free in zip(reference, movable)]
        runs.append({"finish": True, **result.diagnostics,
                     "foot_speed_reference": "prediction" if unprojected is None else "unprojected",
                     "foot_speed_bound_mps": bounds,
                     **({} if placement is None else {"placed_pelvis_weight": FINISH_PLACED_PELVIS_WEIGHT})})
    return result.joints, runs


def parse_schedule(text: str, steps: int) -> set[int]:
    """DDIM loop indices ``k`` (``steps-1`` first .. 0 last) at which to project."""
    text = (text or "none").strip().lower()
    if text == "none":
        return set()
    if m := re.fullmatch(r"end(\d+)", text):
        count = int(m.group(1))
        if not 1 <= count <= steps:
            raise ParameterError("schedule", f"{text}: K must be in 1..{steps}")
        return set(range(count))
    if m := re.fullmatch(r"every(\d+)", text):
        n = int(m.group(1))
        if not 1 <= n <= steps:
            raise ParameterError("schedule", f"{text}: N must be in 1..{steps}")
        return {steps - i for i in range(n, steps + 1, n)}
    if m := re.fullmatch(r"steps:([\d,\s]+)", text):
        chosen = {int(v) for v in m.group(1).split(",") if v.strip()}
        if not chosen or min(chosen) < 1 or max(chosen) > steps:
            raise ParameterError("schedule", f"{text}: steps must be in 1..{steps}")
        return {steps - i for i in chosen}
    raise ParameterError("schedule", f"{text!r}: use none, endK, everyN or steps:A,B,...")

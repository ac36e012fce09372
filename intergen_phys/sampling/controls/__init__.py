"""Interaction control: a held partner, pelvis targets, approach to a distance, keyframes.

Where each control acts in the sampling loop (:mod:`intergen_phys.sampling.loop`):

* **A held person** (reaction generation, person-to-person): one person's motion is taken from
  a clip and held in the model's own feature space by inpainting (every one of its 262
  dimensions, every frame, at every step), so the model generates the other person to fit it.
  The model works in a canonical frame: one person at the origin facing +Z at frame 0, the
  other expressed in that frame (the official two-person alignment). The held person is
  expressed in that frame (:class:`~intergen_phys.motion.heading.FloorFrame`), the generated
  one is produced there, and both are put back in the given clip's world frame, so the held
  person comes out where it went in. Held as person 2, it is canonical in the second slot:
  the official training swaps the two persons at random after the alignment, so the model has
  seen the canonical person in either slot.
* **Pelvis targets** (x, z and optionally yaw of a person at a frame) and **approach**
  (pelvises ``distance`` apart, facing each other, over a frame range) are hard constraints on
  the predicted clean motion: at every step, after the network, each person is moved as a
  whole (turned about its pelvis and shifted on the floor) so that its pelvis meets the targets;
  between target frames the shift is interpolated, beyond the first and last it tapers to zero
  over ``ramp_frames``, so the person walks into place rather than jumping. The next step's
  network sees the corrected motion and fills in legs and feet for it. The targets are met
  exactly by the last step unless a physics projection moves the persons after them (it
  separates penetrating bodies); clip meta records how closely each was met. Approach targets
  follow the motion: the two persons meet around their current midpoint, on the line between them
  at the range's first frame (a per-frame line would flip when generated persons cross).
* **Keyframes**: both persons' poses at chosen frames are set on the predicted clean motion at
  every step, and the difference is blended into ``keyframe_blend`` frames on either side.

Frames of every control are output frames (0-based). Positions are metres in the output's
world frame: the given clip's frame with a held person, the keyframe clip's frame with
keyframes, otherwise the model's frame (floor y = 0, Y up): the canonical frame of its training
data, where person 1 starts at the origin facing +Z, but a sample's persons start wherever the
model puts them (the shipped model: person 1's pelvis 1 to 1.5 m from the origin, facing within
about 30 degrees of +Z); read a sample's start from ``clip.joints[:, 0, 0]`` before writing
targets in its frame. Persons are 0 and 1 here and 1 and 2 on the command line and in files.

The package, by job: :mod:`.specs` (what each control asks for, checked), :mod:`.parsing` (the
command line's text and files), :mod:`.edit` (the edit of the predicted clean motion),
:mod:`.plan` (one window's inpainting, edit, fixed frames and report).
"""

from intergen_phys.sampling.controls.edit import ControlEdit
from intergen_phys.sampling.controls.parsing import parse_approach, parse_frames, read_targets
from intergen_phys.sampling.controls.plan import WindowPlan, plan_window
from intergen_phys.sampling.controls.specs import (
    TARGET_REACH_M,
    TARGET_SPEED_MPS,
    Approach,
    Controls,
    HeldPerson,
    Keyframes,
    PelvisTarget,
)

__all__ = ["TARGET_REACH_M", "TARGET_SPEED_MPS", "Approach", "ControlEdit", "Controls", "HeldPerson", "Keyframes",
           "PelvisTarget", "WindowPlan", "parse_approach", "parse_frames", "plan_window", "read_targets"]

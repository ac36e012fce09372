"""MuJoCo physics: the two-person scene, retargeting, plausibility metrics, projection."""

import os

# Offscreen rendering without a display: MuJoCo reads MUJOCO_GL when it is first imported,
# which happens through this package. A user's own setting wins.
os.environ.setdefault("MUJOCO_GL", "egl")

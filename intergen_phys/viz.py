"""Looking at clips: metric plots, animations (MuJoCo offscreen or a matplotlib skeleton) and a
scene file with keyframes for ``python -m mujoco.viewer``.

Pictures say what they show: every panel has labelled axes with units, nothing is clipped out
of view, contacts are labelled rows, legends sit beside the data; animations carry a caption
(the clip's text, plain or projected, the frame and time) and a camera that keeps both persons
in view, looking across the line between them.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from intergen_phys.errors import IntergenPhysError
from intergen_phys.fileio import atomic_open, atomic_write_text
from intergen_phys.formats.clip import Clip
from intergen_phys.motion.skeleton import BONES
from intergen_phys.physics.metrics import ClipMetrics

PENETRATION_RGBA = (0.95, 0.1, 0.1, 1.0)
PERSON_COLORS = ("tab:blue", "tab:orange")


def plot_metrics(result: ClipMetrics, path: str | Path, title: str = "") -> Path:
    """A PNG over time: the persons' closest distance and penetration, each person's lowest point
    and foot slip, and labelled rows of contacts, flights and load-bearing feet."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pf, m = result.per_frame, result.metrics
    fps = m["fps"]
    time = np.arange(len(pf["penetration_depth_m"])) / fps
    persons = pf["lowest_point_m"].shape[0]
    fig, axes = plt.subplots(4, 1, figsize=(10, 9.5), sharex=True, gridspec_kw={"height_ratios": [1, 1, 1, 1.1]})
    ax = axes[0]
    if persons == 2:
        ax.plot(time, pf["min_distance_m"] * 100, color="tab:blue", label="closest surfaces")
        ax.plot(time, -pf["penetration_depth_m"] * 100, color="tab:red", label="- deepest contact")
        ax.plot(time, -pf["separation_depth_m"] * 100, color="tab:purple", ls="--",
                label="- separation along the pelvis line")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylabel("between persons (cm)\nbelow 0: overlap")
    else:
        ax.text(0.5, 0.5, "one person: no person-person measures", ha="center", va="center", transform=ax.transAxes)
        ax.set_yticks([])
    ax.set_title(title or "physics audit")
    ax = axes[1]
    for p in range(persons):
        ax.plot(time, pf["lowest_point_m"][p] * 100, color=PERSON_COLORS[p], label=f"person {p + 1} lowest point")
    ax.axhline(0, color="k", lw=0.6, label="floor")
    ax.axhline(5, color="gray", lw=0.6, ls=":", label="airborne above (5 cm)")
    ax.set_ylabel("height (cm)")
    ax = axes[2]
    for p in range(persons):
        ax.plot(time[1:], pf["skate_m"][p] * fps, color=PERSON_COLORS[p], ls="--", lw=0.8,
                label=f"person {p + 1} PhysDiff skate (heel/toe within 2 cm)")
        for stance in (s for s in pf["stances"] if s["person"] == p):
            span = time[[stance["start"], min(stance["start"] + stance["frames"] - 1, len(time) - 1)]]
            ax.plot(span, [stance["slip_mps"]] * 2, color=PERSON_COLORS[p], lw=3, alpha=0.7,
                    label=f"person {p + 1} load-bearing stance slip (median)")
    ax.set_ylabel("foot slip (m/s)")
    ax = axes[3]
    rows = []
    if persons == 2:
        rows.append(("persons within 2 cm", pf["contact"]))
        rows.append(("persons overlap > 1 cm", pf["penetration_depth_m"] > 0.01))
    for p in range(persons):
        rows.append((f"person {p + 1} airborne", pf["airborne"][p]))
        rows.append((f"person {p + 1} unsupported", pf["unsupported"][p]))
        rows.append((f"person {p + 1} L foot bears weight", pf["bearing"][p, :, 0]))
        rows.append((f"person {p + 1} R foot bears weight", pf["bearing"][p, :, 1]))
    for i, (_, on) in enumerate(rows):
        on = np.asarray(on, dtype=bool)
        color = "tab:red" if "overlap" in rows[i][0] or "unsupported" in rows[i][0] else "tab:gray"
        ax.fill_between(time, i - 0.4, i + 0.4, where=on, step="mid", color=color, alpha=0.8, lw=0)
    ax.set_yticks(range(len(rows)), [name for name, _ in rows], fontsize=8)
    ax.set_ylim(-0.6, len(rows) - 0.4)
    ax.invert_yaxis()
    ax.set_xlabel("time (s)")
    for ax in axes[:3]:
        handles, labels = ax.get_legend_handles_labels()
        unique = dict(zip(labels, handles))
        if unique:
            ax.legend(unique.values(), unique.keys(), loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
                      frameon=False)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=90)
    plt.close(fig)
    return path


def caption_of(clip: Clip) -> str:
    """The clip's text and whether it is the model's plain output or physics-projected."""
    kind = clip.kind
    if kind == "projected":  # a finished clip projected by `intergen-phys project` has no schedule
        projection = clip.meta["projection"]
        kind += f" ({projection.get('schedule', 'finished clip')}, {projection.get('strength', 'kinematic')})"
    text = clip.text or ""
    return " | ".join(part for part in (text, kind) if part)


def _framing(joints: np.ndarray) -> tuple[np.ndarray, float, float]:
    """A camera target (Z-up), distance and azimuth (degrees) keeping every joint of the clip in
    view, looking across the mean line between the persons so neither hides the other."""
    from intergen_phys.physics.frame import to_zup

    points = to_zup(joints.reshape(-1, 3))
    lo, hi = points.min(0), points.max(0)
    centre = (lo + hi) / 2
    centre[2] = max(centre[2], 0.9)
    across = 90.0
    if joints.shape[0] == 2:
        line = to_zup((joints[1, :, 0] - joints[0, :, 0]).mean(axis=0))
        if np.linalg.norm(line[:2]) > 0.1:
            across = float(np.degrees(np.arctan2(line[1], line[0]))) + 90.0
    extent = float(np.linalg.norm(hi[:2] - lo[:2]))
    return centre, max(3.0, 1.2 * extent + 1.5), across


def _frame_times(frames: int, clip_fps: float, fps: float) -> np.ndarray:
    """The clip frames shown at exactly ``fps``: frame ``round(k * clip_fps / fps)`` for each output frame k."""
    count = max(1, int(np.floor((frames - 1) * fps / clip_fps)) + 1)
    return np.minimum(np.round(np.arange(count) * clip_fps / fps).astype(int), frames - 1)


def _draw_caption(image: np.ndarray, lines: list[str]) -> np.ndarray:
    """``lines`` drawn at the top, each wrapped to the image's width (PIL's default font, ~6 px a character)."""
    import textwrap

    from PIL import Image, ImageDraw

    canvas = Image.fromarray(image)
    draw = ImageDraw.Draw(canvas)
    y = 4
    wrapped = [part for line in lines for part in textwrap.wrap(line, width=max(12, (image.shape[1] - 12) // 6))]
    for line in wrapped:
        box = draw.textbbox((6, y), line)
        draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(255, 255, 255))
        draw.text((6, y), line, fill=(0, 0, 0))
        y = box[3] + 5
    return np.asarray(canvas)


def _frames_mujoco(clip: Clip, width: int, height: int, shown: np.ndarray) -> list[np.ndarray]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    from intergen_phys.physics.retarget import retarget, scene_for

    scene = scene_for(clip.joints)
    qpos = retarget(scene, clip.joints)
    m, d = scene.model, scene.data
    base = m.geom_rgba.copy()
    images = []
    renderer = mujoco.Renderer(m, height, width)
    try:
        centre, distance, azimuth = _framing(clip.joints)
        cam = mujoco.MjvCamera()
        cam.lookat[:] = centre
        cam.distance, cam.azimuth, cam.elevation = distance, azimuth, -12.0
        for t in shown:
            d.qpos[:] = qpos[t]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            mujoco.mj_camlight(m, d)
            m.geom_rgba[:] = base
            n = d.ncon
            g, dist = d.contact.geom[:n], d.contact.dist[:n]
            for a, b in g[scene.between_persons(g) & (dist < 0)]:
                m.geom_rgba[a] = m.geom_rgba[b] = PENETRATION_RGBA
            renderer.update_scene(d, camera=cam)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
        m.geom_rgba[:] = base
    return images


def _frames_matplotlib(clip: Clip, width: int, height: int, shown: np.ndarray) -> list[np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    joints = clip.joints
    lo, hi = joints.reshape(-1, 3).min(0), joints.reshape(-1, 3).max(0)
    images = []
    fig = plt.figure(figsize=(width / 100, height / 100), dpi=100)
    ax = fig.add_subplot(projection="3d")
    for t in shown:
        ax.cla()
        for p, color in zip(range(joints.shape[0]), PERSON_COLORS):
            for a, b in BONES:
                seg = joints[p, t, [a, b]]
                ax.plot(seg[:, 0], seg[:, 2], seg[:, 1], color=color, lw=2)
        ax.set_xlim(lo[0], hi[0]), ax.set_ylim(lo[2], hi[2]), ax.set_zlim(0, max(hi[1], 1.0))
        ax.set_axis_off()
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    return images


def render_clip(clip: Clip, out: str | Path, width: int = 480, height: int = 360, fps: float | None = None,
                backend: str = "auto", caption: str | None = None, progress: bool = False) -> tuple[Path, str]:
    """Animate ``clip`` to ``out`` (``.mp4`` or ``.gif``); returns the path and the backend used.

    ``backend="auto"`` tries MuJoCo's offscreen renderer (penetrating geoms drawn red) and falls
    back to a matplotlib skeleton when no OpenGL context can be made. ``fps`` (default: the
    clip's, at most 15 for GIFs) is the animation's rate exactly: the clip frame nearest each
    output time is shown. Every frame carries ``caption`` (default :func:`caption_of`), the
    frame number and the time. ``progress`` shows a bar over the frames drawn.
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise IntergenPhysError("animations are written as .mp4 or .gif", out)
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise IntergenPhysError(f"fps must be > 0, got {fps}", out)
    fps = float(fps or (min(clip.fps, 15.0) if suffix == ".gif" else clip.fps))
    shown = _frame_times(clip.num_frames, clip.fps, fps)
    if progress:
        from tqdm import tqdm

        shown = tqdm(shown, desc=f"render {out.name}", unit="frame", leave=False)
    used = backend
    if backend == "auto" and os.environ.get("MUJOCO_GL", "glfw") == "glfw" and not os.environ.get("DISPLAY"):
        backend = "matplotlib"  # mujoco was imported for a window system that is not there
    if backend in ("auto", "mujoco"):
        try:
            images = _frames_mujoco(clip, width, height, shown)
            used = "mujoco"
        except Exception as err:  # no GL context (e.g. no EGL/OSMesa): fall back, say so
            if backend == "mujoco":
                raise IntergenPhysError(f"MuJoCo rendering failed ({err})", out) from err
            images, used = _frames_matplotlib(clip, width, height, shown), "matplotlib"
    else:
        images = _frames_matplotlib(clip, width, height, shown)
    caption = caption_of(clip) if caption is None else caption
    images = [_draw_caption(image, [caption, f"frame {t} / {clip.num_frames - 1}, {t / clip.fps:.2f} s"]
                            if caption else [f"frame {t} / {clip.num_frames - 1}, {t / clip.fps:.2f} s"])
              for image, t in zip(images, _frame_times(clip.num_frames, clip.fps, fps))]
    import imageio.v3 as iio

    with atomic_open(out, "wb") as handle:
        if suffix == ".gif":
            iio.imwrite(handle, np.stack(images), extension=".gif", duration=1000.0 / fps, loop=0)
        else:
            iio.imwrite(handle, np.stack(images), extension=".mp4", fps=fps, codec="libx264", macro_block_size=8)
    return out, used


def export_scene(clip: Clip, out_dir: str | Path) -> Path:
    """``out_dir/scene.xml``: the clip's scene with one keyframe per frame (``key`` time = frame/fps).

    Open with ``python -m mujoco.viewer --mjcf out_dir/scene.xml`` and step through the keys.
    """
    from intergen_phys.physics.retarget import retarget, scene_for

    scene = scene_for(clip.joints)
    qpos = retarget(scene, clip.joints)
    for t in range(qpos.shape[0]):
        scene.spec.add_key(name=f"frame{t:04d}", time=t / clip.fps, qpos=qpos[t].tolist())
    path = Path(out_dir) / "scene.xml"
    atomic_write_text(path, scene.spec.to_xml())
    return path

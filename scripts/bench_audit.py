"""Audit speed on one core: frames per second of the whole audit of a 300-frame two-person clip
(scene + retarget + mj_kinematics/mj_collision + metrics), its breakdown, and the same
person-person collision check done with a mesh baseline (trimesh capsule meshes in a
python-fcl CollisionManager) on the same poses, side by side in one run. Then the cost per clip
against its length (100 to 10,000 frames), and ``intergen-phys audit`` end to end on a folder of
``--folder`` clips of 120-300 frames with ``--workers 1`` and ``--workers 2`` (process start,
imports and report writing included), against the single-clip rate times the workers.

    python scripts/bench_audit.py [--frames 300] [--repeats 7] [--folder 1000] [--paths native avx2]

Needs the bench extra for the baseline: pip install -e '.[bench]' (python-fcl).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from intergen_phys.data.synthetic import walk
from intergen_phys.formats.clip import Clip, save_clip
from intergen_phys.physics.capsules import geom_capsules
from intergen_phys.physics.metrics import measure
from intergen_phys.physics.retarget import retarget, scene_for
from intergen_phys.physics.scene import run_poses

sys.path.insert(0, str(Path(__file__).resolve().parent))
from kernel_paths import rerun_as_avx2_user  # noqa: E402  (a script beside this one)


def two_person_clip(frames: int, offset: float = 0.1) -> np.ndarray:
    """Two people walking toward each other, meeting and overlapping a little (contacts happen)."""
    a = walk(frames, start=(0.0, -1.2), heading=0.0, stop_after=frames // 3)
    b = walk(frames, start=(offset, 1.2), heading=np.pi, stop_after=frames // 3, phase=np.pi)
    return np.stack([a, b])


def folder_throughput(count: int, single_rate: float) -> None:
    """``intergen-phys audit`` on ``count`` clips with 1 and 2 workers, side by side."""
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        clips = Path(tmp, "clips")
        clips.mkdir()
        frames = rng.integers(120, 301, size=count)
        for i, n in enumerate(frames):
            save_clip(Clip(two_person_clip(int(n), offset=float(rng.uniform(-0.3, 0.3)))), clips / f"{i:05d}.npz")
        total = int(frames.sum())
        print(f"intergen-phys audit on {count} clips of 120-300 frames ({total} two-person frames), end to end:")
        walls = {}
        for workers in (1, 2):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "intergen_phys", "audit", str(clips), "--out",
                            str(Path(tmp, f"out{workers}")), "--workers", str(workers)],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            walls[workers] = time.perf_counter() - start
            rate = total / walls[workers]
            print(f"  --workers {workers}: {walls[workers]:6.1f} s  {rate:8.0f} frames/s  "
                  f"= {rate / (single_rate * workers):.0%} of the single-clip rate x {workers}")
        print(f"  ratio --workers 2 / --workers 1: {walls[1] / walls[2]:.2f}x")


def timed(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def mesh_baseline(scene, poses) -> tuple[float, int]:
    """Person-person collision per frame with trimesh + python-fcl on capsule meshes of the same geoms."""
    import trimesh

    persons = [np.flatnonzero(scene.geom_person == p) for p in range(2)]
    managers, meshes = [], []
    for geoms in persons:
        manager = trimesh.collision.CollisionManager()
        p, q, r = geom_capsules(scene.model, poses.geom_xpos[:1], poses.geom_xmat[:1], geoms)
        for i, g in enumerate(geoms):
            height = float(np.linalg.norm(q[0, i] - p[0, i]))
            mesh = trimesh.creation.capsule(height=max(height, 1e-6), radius=float(r[i]), count=[12, 12])
            mesh.apply_translation([0, 0, -height / 2])  # trimesh capsules start at z = 0
            manager.add_object(str(g), mesh)
            meshes.append(mesh)
        managers.append(manager)
    start = time.perf_counter()
    hits = 0
    for t in range(poses.geom_xpos.shape[0]):
        for manager, geoms in zip(managers, persons):
            for g in geoms:
                transform = np.eye(4)
                transform[:3, :3], transform[:3, 3] = poses.geom_xmat[t, g], poses.geom_xpos[t, g]
                manager.set_transform(str(g), transform)
        hits += bool(managers[0].in_collision_other(managers[1]))
    return time.perf_counter() - start, hits


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--folder", type=int, default=1000, help="clips in the end-to-end run (0: skip it)")
    parser.add_argument("--paths", nargs="+", choices=["native", "avx2"], default=["native"],
                        help="also the one-clip figures with NumPy's and torch's AVX2 paths forced (an AVX-512 CPU "
                             "measuring an AVX2 user's; MuJoCo runs its own build either way)")
    args = parser.parse_args()
    if "avx2" in args.paths:
        print("== avx2 path (NumPy's AVX-512 targets and ATen's disabled: scripts/kernel_paths.py):", flush=True)
        if not rerun_as_avx2_user([sys.executable, __file__, "--frames", str(args.frames),
                                   "--repeats", str(args.repeats), "--folder", "0"]):
            print("  this CPU has no AVX-512: its own figures are the AVX2 ones")
        if "native" not in args.paths:
            return
        print("== native path:", flush=True)
    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cores[0]})
    joints = two_person_clip(args.frames)
    measure(joints, 30.0)  # warm up

    total, result = timed(lambda: measure(joints, 30.0), args.repeats)
    t_scene, scene = timed(lambda: scene_for(joints), args.repeats)
    t_retarget, qpos = timed(lambda: retarget(scene, joints), args.repeats)
    t_poses, poses = timed(lambda: run_poses(scene, qpos), args.repeats)
    t_metrics = total - t_scene - t_retarget - t_poses
    frames = args.frames
    print(f"audit of a {frames}-frame two-person clip on one core (median of {args.repeats}):")
    print(f"  whole audit        {total * 1000:7.1f} ms   {frames / total:8.0f} frames/s")
    for name, value in [("scene build", t_scene), ("retarget (IK)", t_retarget),
                        ("mj_kinematics+mj_collision", t_poses), ("metrics", t_metrics)]:
        print(f"    {name:26s} {value * 1000:7.1f} ms")
    print(f"  contacts person-person: {int((result.per_frame['penetration_depth_m'] > 0).sum())} frames "
          f"with penetration, max {result.metrics['penetration_max_m'] * 100:.1f} cm")
    print("cost per clip against its length (one core):")
    for n in (100, 300, 1000, 10000):
        clip = two_person_clip(n)
        seconds, _ = timed(lambda clip=clip: measure(clip, 30.0), 3 if n < 10000 else 1)
        print(f"  {n:6d} frames {seconds * 1000:9.1f} ms  {seconds / n * 1e6:6.1f} us/frame")
    try:
        mesh_time, hits = mesh_baseline(scene, poses)
    except (ImportError, ValueError) as err:  # trimesh raises ValueError when python-fcl is missing
        print(f"  mesh baseline skipped: {err} (pip install -e '.[bench]')")
    else:
        report_mesh(total, t_poses, mesh_time, hits, frames)
    if args.folder:
        os.sched_setaffinity(0, set(cores))  # the workers get every core
        folder_throughput(args.folder, frames / total)


def report_mesh(total: float, t_poses: float, mesh_time: float, hits: int, frames: int) -> None:
    with_mesh = total - t_poses + mesh_time
    print(f"  mesh baseline collision (trimesh capsule meshes + python-fcl): {mesh_time * 1000:7.1f} ms, "
          f"{hits} frames in collision")
    print(f"  the same audit with the mesh collision step: {with_mesh * 1000:7.1f} ms "
          f"{frames / with_mesh:8.0f} frames/s")
    print(f"  ratio: MuJoCo audit {with_mesh / total:.1f}x faster overall, "
          f"{mesh_time / t_poses:.1f}x faster in the collision step")


if __name__ == "__main__":
    main()

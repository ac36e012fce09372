"""The CPU kernel paths this machine can force, and a command run under each of them.

PyTorch picks its vectorised loops (ATen), its BLAS (MKL) and its oneDNN kernels for the CPU it runs
on; float32 results then differ in their last bits between a laptop with AVX2 and a server with
AVX-512. The parity tests must hold on all of them, so CI runs them again with the narrower paths
forced by environment variables:

- ``scalar``: ``ATEN_CPU_CAPABILITY=default`` (ATen's non-vectorised loops),
  ``MKL_ENABLE_INSTRUCTIONS=SSE4_2``, ``ONEDNN_MAX_CPU_ISA=SSE41``, one thread;
- ``avx2`` (only where the CPU has AVX-512, so that it is a different path from ``native``):
  ``ATEN_CPU_CAPABILITY=avx2``, ``MKL_ENABLE_INSTRUCTIONS=AVX2``, ``ONEDNN_MAX_CPU_ISA=AVX2``;
- ``native-1thread``: the CPU's own paths on one thread (reductions split across threads sum in
  another order).

``python scripts/kernel_paths.py list`` prints them; ``python scripts/kernel_paths.py run -- CMD ...``
runs CMD once per forced path (not ``native`` with the default threads: that is the default test run)
and exits non-zero if any run fails.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

SCALAR = {"ATEN_CPU_CAPABILITY": "default", "MKL_ENABLE_INSTRUCTIONS": "SSE4_2", "ONEDNN_MAX_CPU_ISA": "SSE41",
          "OMP_NUM_THREADS": "1"}
# NumPy's own dispatch too (2.x groups AVX-512 as X86_V4 and the AVX512_* targets; unknown names are ignored).
AVX2 = {"ATEN_CPU_CAPABILITY": "avx2", "MKL_ENABLE_INSTRUCTIONS": "AVX2", "ONEDNN_MAX_CPU_ISA": "AVX2",
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR"}


def cpu_flags(cpuinfo: str | None = None) -> set[str]:
    """The CPU's feature flags from ``/proc/cpuinfo`` (empty where it cannot be read)."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return set()
    for line in cpuinfo.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def avx2_user_environment(flags: set[str] | None = None) -> dict[str, str]:
    """This process's environment as on an AVX2 user's CPU, for benchmarks run on an AVX-512 one:
    the AVX2 kernels forced (:data:`AVX2`) and the CPU flags that ``--precision auto`` reads
    emulated without the AVX-512 and AMX ones (``INTERGEN_PHYS_CPU_FLAGS``). MuJoCo and ONNX
    Runtime pick their own instructions and cannot be held to AVX2 this way."""
    flags = cpu_flags() if flags is None else flags
    kept = sorted(f for f in flags if not f.startswith(("avx512", "amx")))
    return {**os.environ, **AVX2, "INTERGEN_PHYS_CPU_FLAGS": " ".join(kept)}


def rerun_as_avx2_user(command: list[str]) -> bool:
    """Run ``command`` (a benchmark rerunning itself) in :func:`avx2_user_environment`, where this
    CPU has AVX-512 (else it has nothing to force; returns whether it ran). A failed run raises."""
    if "avx512f" not in cpu_flags():
        return False
    subprocess.run(command, env=avx2_user_environment(), check=True)
    return True


def kernel_paths(flags: set[str] | None = None) -> dict[str, dict[str, str]]:
    """Name -> environment of each kernel path this CPU can run, ``native`` (nothing forced) first."""
    flags = cpu_flags() if flags is None else flags
    paths = {"native": {}, "native-1thread": {"OMP_NUM_THREADS": "1"}, "scalar": SCALAR}
    if "avx512f" in flags:
        paths["avx2"] = AVX2
    return paths


def shell_form(env: dict[str, str]) -> str:
    """``env`` as a shell prefix a user can paste (values with spaces quoted)."""
    return " ".join(f"{k}={shlex.quote(v)}" for k, v in env.items())


def run_under_each(command: list[str], include_native: bool = False) -> int:
    """Run ``command`` once per forced kernel path; the number of failed runs."""
    failed = 0
    for name, env in kernel_paths().items():
        if name == "native" and not include_native:
            continue
        shown = shell_form(env)
        print(f"== kernel path {name}: {shown}", flush=True)
        if subprocess.run(command, env={**os.environ, **env}).returncode != 0:
            print(f"== kernel path {name}: FAILED", flush=True)
            failed += 1
    return failed


def main(argv: list[str]) -> int:
    if argv[:1] == ["list"]:
        for name, env in kernel_paths().items():
            print(f"{name:15s} " + (shell_form(env) or "(the CPU's own paths)"))
        return 0
    if argv[:1] == ["run"] and "--" in argv and argv.index("--") + 1 < len(argv):
        return 1 if run_under_each(argv[argv.index("--") + 1:]) else 0
    print("usage: kernel_paths.py list | run -- CMD [ARG...]", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

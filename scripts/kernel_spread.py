"""How far the parity results move across CPU kernel paths, beside the tolerances the tests allow.

Runs the parity tests (``pytest -m parity``) once per kernel path of ``scripts/kernel_paths.py``
(native included) with ``INTERGEN_PHYS_SPREAD_LOG`` set, so every ``tests/numeric.assert_close``
records the difference it measured against the official reference vectors, and prints one row per
comparison: the largest relative difference (``max|diff| / max|want|``) on each path, the largest
over all paths, the tolerance, and their ratio (the margin left).

    python scripts/kernel_spread.py            # all paths this CPU has
    python scripts/kernel_spread.py --json F   # also write the table as JSON
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from kernel_paths import cpu_flags, kernel_paths  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def measure(env: dict[str, str]) -> tuple[dict[str, dict], int]:
    """Run the parity tests under ``env``: ``({name: {"rel", "abs", "tolerance"}}``, the largest seen,
    and pytest's exit code)."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "spread.jsonl"
        run_env = {**os.environ, **env, "INTERGEN_PHYS_SPREAD_LOG": str(log), "HF_HUB_OFFLINE": "1"}
        code = subprocess.run([sys.executable, "-m", "pytest", "-q", "-m", "parity", "-p", "no:cacheprovider"],
                              cwd=ROOT, env=run_env, stdout=subprocess.DEVNULL).returncode
        rows: dict[str, dict] = {}
        if log.exists():
            for line in log.read_text().splitlines():
                entry = json.loads(line)
                seen = rows.get(entry["name"])
                if seen is None or entry["rel"] > seen["rel"]:
                    rows[entry["name"]] = entry
        return rows, code


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="also write the table here")
    args = parser.parse_args()
    import platform

    flags = cpu_flags()
    isa = [f for f in ("avx2", "fma", "avx512f", "avx512_bf16", "amx_tile") if f in flags]
    print(f"CPU: {platform.processor() or platform.machine()}, flags {' '.join(isa) or 'unknown'}")
    paths = kernel_paths(flags)
    results = {}
    for name, env in paths.items():
        rows, code = measure(env)
        results[name] = rows
        print(f"  {name}: {len(rows)} comparisons, pytest exit {code}", flush=True)
    names = sorted({n for rows in results.values() for n in rows})
    columns = " ".join(f"{p:>14s}" for p in paths)
    print(f"{'comparison':44s} {columns} {'max':>9s} {'tolerance':>9s} {'margin':>7s}")
    table = []
    for n in names:
        per_path = [results[p].get(n, {}).get("rel") for p in paths]
        seen = [v for v in per_path if v is not None]
        worst = max(seen)
        tolerance = next(results[p][n]["tolerance"] for p in paths if n in results[p])
        margin = tolerance / worst if worst > 0 else float("inf")
        cells = " ".join(f"{v:14.2e}" if v is not None else f"{'-':>14s}" for v in per_path)
        print(f"{n:44s} {cells} {worst:9.2e} {tolerance:9.2e} {margin:7.1f}")
        table.append({"name": n, "per_path": dict(zip(paths, per_path)), "max": worst, "tolerance": tolerance})
    if args.json:
        Path(args.json).write_text(json.dumps({"paths": paths, "rows": table}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

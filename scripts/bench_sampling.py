"""Seconds per 50-step guided sample for the tiny, small and paper presets on this CPU, fp32, bf16
and int8 (dynamic quantisation of the Linear layers), with what ``--fast`` picks here (its precision,
``precision="auto"``, and DPM-Solver++(2M) in ``FAST_STEPS`` steps: the ``--fast`` column is the whole
fast mode against the official fp32 DDIM-50 loop), the breakdown per DDIM step, measured side by side
in one run, then where one fp32 DDIM step's time goes (torch.profiler, operators grouped: matrix
products, fused attention, copies and concatenation, normalisation, element-wise) for the first preset.

Weights are random (speed does not depend on them); the text embedding is a fixed random
vector (text encoding is a one-off ~10 ms per prompt and is excluded).

    python scripts/bench_sampling.py [--frames 210] [--steps 50] [--presets tiny small paper] [--no-profile]
                                     [--paths native avx2]

``--paths native avx2`` measures both kinds of user CPU in one run on an AVX-512 machine: the rows
of ``avx2`` come from this script run again with the AVX2 kernels forced
(``ATEN_CPU_CAPABILITY=avx2``, ``ONEDNN_MAX_CPU_ISA=AVX2``, ``MKL_ENABLE_INSTRUCTIONS=AVX2``, NumPy's
AVX-512 targets disabled: oneDNN then has no native bf16 either) and the CPU flags that ``--fast``'s
choice reads emulated as an AVX2 CPU's (``kernel_paths.rerun_as_avx2_user``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

from intergen_phys.model.denoiser import InterDenoiser, preset
from intergen_phys.model.schedule import FAST_STEPS
from intergen_phys.sampling.loop import ddim_loop
from intergen_phys.sampling.precision import candidates, cpu_flags, fastest, prepare

sys.path.insert(0, str(Path(__file__).resolve().parent))
from kernel_paths import rerun_as_avx2_user  # noqa: E402  (a script beside this one)


def bench(name: str, precision: str, frames: int, steps: int, solver: str = "ddim") -> tuple[float, int]:
    torch.manual_seed(0)
    model = InterDenoiser(preset(name)).eval()
    params = model.num_parameters()
    net = prepare(model, precision)
    cond = torch.randn(1, model.config.text_dim)
    noise = torch.randn(1, frames, 2 * model.config.input_dim)
    with torch.inference_mode():
        ddim_loop(net, cond, noise, steps=2)  # warm up
        start = time.perf_counter()
        ddim_loop(net, cond, noise, steps=steps, solver=solver)
        seconds = time.perf_counter() - start
    return seconds, params


#: Profiler operator names by what they do (the rest is "other").
OP_GROUPS = {
    "matrix products (Linear, projections)": ("aten::addmm", "aten::mm", "aten::bmm"),
    "fused attention (SDPA kernel)": ("aten::_scaled_dot_product_flash_attention_for_cpu",
                                      "aten::_scaled_dot_product_attention_math"),
    "copies and concatenation": ("aten::copy_", "aten::cat", "aten::clone", "aten::contiguous"),
    "layer norm": ("aten::native_layer_norm",),
    "element-wise (add, mul, GELU, SiLU)": ("aten::add", "aten::add_", "aten::mul", "aten::gelu", "aten::silu",
                                            "aten::sub", "aten::div"),
}


def profile_step(name: str, frames: int, steps: int = 10) -> None:
    """Self CPU time per DDIM step by operator group, fp32."""
    from torch.profiler import ProfilerActivity, profile

    torch.manual_seed(0)
    model = InterDenoiser(preset(name)).eval()
    cond = torch.randn(1, model.config.text_dim)
    noise = torch.randn(1, frames, 2 * model.config.input_dim)
    with torch.inference_mode():
        ddim_loop(model, cond, noise, steps=2)
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            ddim_loop(model, cond, noise, steps=steps)
    totals = {group: 0.0 for group in OP_GROUPS} | {"other": 0.0}
    for event in prof.key_averages():
        group = next((g for g, ops in OP_GROUPS.items() if event.key in ops), "other")
        totals[group] += event.self_cpu_time_total / 1000 / steps  # microseconds -> ms per step
    whole = sum(totals.values())
    print(f"where one fp32 DDIM step goes ({name}, {frames} frames, {whole:.1f} ms/step under the profiler):")
    for group, ms in sorted(totals.items(), key=lambda kv: -kv[1]):
        print(f"  {group:40s} {ms:7.2f} ms  {ms / whole:6.1%}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=210)
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--presets", nargs="+", default=["tiny", "small", "paper"])
    parser.add_argument("--no-profile", action="store_true", help="skip the per-step profile")
    parser.add_argument("--paths", nargs="+", choices=["native", "avx2"], default=["native"],
                        help="kernel paths to measure: this CPU's own, and AVX2 forced (on an AVX-512 CPU)")
    parser.add_argument("--rows-only", action="store_true", help=argparse.SUPPRESS)  # the avx2 run's rows
    args = parser.parse_args()
    if not args.rows_only:
        print(f"{args.steps}-step guided DDIM (CFG batch of 2, both persons batched), {args.frames} frames, "
              f"{torch.get_num_threads()} threads")
        print(f"{'path':7s} {'preset':8s} {'params':>12s} {'fp32 s':>8s} {'bf16 s':>8s} {'int8 s':>8s} "
              f"{'fp32 ms/step':>13s} {'bf16 / fp32':>12s} {'int8 / fp32':>12s} {'--fast s':>9s} "
              f"{'--fast / fp32':>14s}")
    for path in args.paths:
        if path == "avx2":
            command = [sys.executable, __file__, "--rows-only", "--no-profile", "--frames", str(args.frames),
                       "--steps", str(args.steps), "--paths", "native", "--presets", *args.presets]
            if not rerun_as_avx2_user(command):
                print("avx2    (this CPU has no AVX-512: its native rows are the AVX2 ones)")
            continue
        label = torch.backends.cpu.get_cpu_capability().lower()  # the ATen kernels that run
        for name in args.presets:
            seconds = {}
            for precision in ("fp32", "bf16", "int8"):
                seconds[precision], params = bench(name, precision, args.frames, args.steps)
            fp32 = seconds["fp32"]
            torch.manual_seed(0)
            model = InterDenoiser(preset(name)).eval()
            inputs = (torch.zeros(2, min(args.frames, 120), 2 * model.config.input_dim),
                      torch.zeros(2, dtype=torch.long), torch.zeros(2, model.config.text_dim))
            tried = candidates(cpu_flags())
            kept = fastest(model, tried, inputs)[0]
            fast, _ = bench(name, kept, args.frames, FAST_STEPS, solver="dpm++2m")
            print(f"{label:7s} {name:8s} {params:12,d} {fp32:8.2f} {seconds['bf16']:8.2f} {seconds['int8']:8.2f} "
                  f"{fp32 / args.steps * 1000:13.1f} {fp32 / seconds['bf16']:11.2f}x {fp32 / seconds['int8']:11.2f}x "
                  f"{fast:9.2f} {fp32 / fast:9.2f}x {kept} (of {'/'.join(tried)}) + dpm++2m {FAST_STEPS}",
                  flush=True)
    if not args.no_profile and not args.rows_only:
        profile_step("small" if "small" in args.presets else args.presets[0], args.frames)


if __name__ == "__main__":
    main()

"""ONNX Runtime (CPU provider) against eager PyTorch for the denoiser: one network call at the
sampling batch (guidance's two branches), and a whole 50-step guided DDIM loop, for the tiny and
small presets at 1 and 2 threads, side by side in one run; the largest output difference beside.

    python scripts/bench_onnx.py [--frames 210] [--steps 50] [--presets tiny small] [--repeats 5]

Needs the onnx extra (``pip install -e '.[onnx]'``: onnx, onnxruntime, onnxscript); the backend is
measured here, and shipped only where it is faster. Weights are random, N(0, 0.02) (speed does not
depend on them; the official zero output layer would make every difference 0). The model is
exported once per preset with ``torch.onnx.export`` (dynamo exporter, dynamic batch and frames) and
run by an ``InferenceSession`` whose intra-op threads match torch's.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from functools import partial
from pathlib import Path

import torch

from intergen_phys.model.denoiser import InterDenoiser, preset
from intergen_phys.sampling.loop import ddim_loop


class OrtNet:
    """An ONNX Runtime session called like the denoiser: ``net(x, t, cond, mask=None) -> x0``."""

    def __init__(self, path: Path, threads: int) -> None:
        import onnxruntime as ort

        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])

    def __call__(self, x, t, cond, mask=None):
        out = self.session.run(None, {"x": x.numpy(), "t": t.numpy(), "cond": cond.numpy()})[0]
        return torch.from_numpy(out)


def export(model: InterDenoiser, frames: int, folder: Path) -> Path:
    x = torch.zeros(2, frames, 2 * model.config.input_dim)
    t = torch.zeros(2, dtype=torch.long)
    cond = torch.zeros(2, model.config.text_dim)
    path = folder / "denoiser.onnx"
    batch, length = torch.export.Dim("batch", min=1), torch.export.Dim("frames", min=2, max=1024)
    torch.onnx.export(model, (x, t, cond), str(path), input_names=["x", "t", "cond"], output_names=["x0"],
                      dynamic_shapes=({0: batch, 1: length}, {0: batch}, {0: batch}),
                      dynamo=True, optimize=True)
    return path


def timed(fn, repeats: int) -> float:
    fn()  # warm up
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - start)
    return statistics.median(runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=210)
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--presets", nargs="+", default=["tiny", "small"])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    import onnxruntime

    print(f"onnxruntime {onnxruntime.__version__}, torch {torch.__version__}; one call = the guided batch of 2, "
          f"{args.frames} frames; loop = {args.steps}-step guided DDIM")
    print(f"{'preset':8s} {'threads':>7s} {'eager ms':>9s} {'ort ms':>8s} {'ort/eager':>10s} {'eager loop s':>13s} "
          f"{'ort loop s':>11s} {'loop ratio':>11s} {'max |diff|':>11s}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.presets:
            torch.manual_seed(0)
            model = InterDenoiser(preset(name)).eval()
            with torch.no_grad():  # the output layer starts at zero (official): give every weight a value
                for param in model.parameters():
                    param.normal_(0, 0.02)
            path = export(model, args.frames, Path(tmp))
            x = torch.randn(2, args.frames, 2 * model.config.input_dim)
            t = torch.tensor([500, 500])
            cond = torch.randn(2, model.config.text_dim)
            noise = torch.randn(1, args.frames, 2 * model.config.input_dim)
            for threads in (1, 2):
                torch.set_num_threads(threads)
                ort_net = OrtNet(path, threads)
                with torch.inference_mode():
                    want = model(x, t, cond)
                    diff = float((ort_net(x, t, cond) - want).abs().max())
                    eager_call = timed(partial(model, x, t, cond), args.repeats)
                    ort_call = timed(partial(ort_net, x, t, cond), args.repeats)
                    eager_loop = timed(partial(ddim_loop, model, cond[:1], noise, steps=args.steps), 1)
                    ort_loop = timed(partial(ddim_loop, ort_net, cond[:1], noise, steps=args.steps), 1)
                print(f"{name:8s} {threads:7d} {eager_call * 1000:9.1f} {ort_call * 1000:8.1f} "
                      f"{eager_call / ort_call:9.2f}x {eager_loop:13.2f} {ort_loop:11.2f} "
                      f"{eager_loop / ort_loop:10.2f}x {diff:11.2e}")
    print("ratios are speed-ups of ONNX Runtime over eager PyTorch (above 1: ORT faster)")


if __name__ == "__main__":
    main()

"""Which arithmetic the network runs in: fp32, bf16 or int8, chosen for the CPU at hand.

bf16 is fast only where the CPU multiplies it natively (AVX512_BF16, AMX-BF16); elsewhere every
bf16 matrix product is emulated, and a 50-step sample measured five times slower than fp32 on an
AVX2 EPYC (issue 21). int8 dynamic quantisation of the Linear layers (weights int8, activations
quantised per call; ``torch.ao.quantization.quantize_dynamic``) runs on fbgemm's AVX2 and AVX-512
kernels on every x86 CPU, but it costs quality: on the shipped model (``scripts/eval_solvers.py
--int8``) skate rose 7.9 -> 20.7 mm, the skate flag 45 -> 88 % of samples, bone drift 41 -> 89 %, and
the samples that do what their text says fell 98 -> 70 %. So ``precision="auto"`` (``sample --fast``)
chooses only among the precisions that keep the model's output: it times one network call in fp32
and, where the CPU has it natively, bf16 (:func:`candidates`), and keeps the faster
(:func:`fastest`), never slower than fp32; :func:`choose` is the same choice from the CPU flags
alone (bf16 where native, else fp32). int8 runs only when asked for. The clip's
``meta["precision"]`` records what ran and why.
"""

from __future__ import annotations

import copy
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import torch

PRECISIONS = ("fp32", "bf16", "int8", "auto")
#: CPU flags (as Linux's /proc/cpuinfo names them) that multiply bf16 natively.
NATIVE_BF16_FLAGS = frozenset({"avx512_bf16", "amx_bf16"})


def cpu_flags(cpuinfo: str | Path = "/proc/cpuinfo") -> frozenset[str]:
    """The CPU's feature flags (lower case); empty where the file is not there (not Linux).

    ``INTERGEN_PHYS_CPU_FLAGS`` (space separated) replaces them, to emulate another CPU."""
    forced = os.environ.get("INTERGEN_PHYS_CPU_FLAGS")
    if forced is not None:
        return frozenset(forced.lower().split())
    try:
        text = Path(cpuinfo).read_text(encoding="utf-8", errors="replace")
    except OSError:
        return frozenset()
    for line in text.splitlines():
        if line.lower().startswith(("flags", "features")) and ":" in line:
            return frozenset(line.split(":", 1)[1].lower().split())
    return frozenset()


@dataclass(frozen=True)
class Choice:
    """What runs (``fp32``, ``bf16`` or ``int8``) and why, for the clip's meta."""

    precision: str
    reason: str

    def as_meta(self) -> dict:
        return {"precision": self.precision, "reason": self.reason}


def candidates(flags: frozenset[str]) -> list[str]:
    """The precisions ``auto`` tries on a CPU with ``flags``: fp32 always, bf16 where it is native
    (int8 never: its quality cost, module docstring)."""
    return ["fp32", "bf16"] if NATIVE_BF16_FLAGS & flags else ["fp32"]


def fastest(model: torch.nn.Module, names: list[str], inputs: tuple, repeats: int = 3,
            clock=time.perf_counter) -> tuple[str, dict[str, float], dict]:
    """The fastest of ``names`` for ``model`` on ``inputs`` (one network call, best of ``repeats``
    after a warm-up), the seconds each took and the prepared networks: whichever is quickest on
    this CPU and this model, so ``auto`` is never slower than fp32 by more than the timing's noise
    (int8 loses on small models, where quantising the activations costs more than the products save)."""
    seconds, nets = {}, {}
    with torch.inference_mode():
        for name in names:
            nets[name] = net = prepare(model, name)
            net(*inputs)
            best = float("inf")
            for _ in range(repeats):
                began = clock()
                net(*inputs)
                best = min(best, clock() - began)
            seconds[name] = best
    return min(seconds, key=seconds.get), seconds, nets


def resolve(requested: str, model: torch.nn.Module, inputs: tuple) -> tuple[Choice, object]:
    """The :class:`Choice` for ``requested`` and the network to call: ``auto`` times the
    :func:`candidates` of this CPU on ``inputs`` (the model at a sampling batch), the others
    follow :func:`choose`."""
    flags = cpu_flags()
    choice = choose(requested, flags)
    if requested != "auto":
        return choice, prepare(model, choice.precision)
    names = candidates(flags)
    if names == ["fp32"]:  # nothing to time against
        return Choice("fp32", "auto: no native bf16 here, and int8 is never chosen for you (it costs quality)"), \
            prepare(model, "fp32")
    name, seconds, nets = fastest(model, names, inputs)
    timings = ", ".join(f"{k} {v * 1000:.1f} ms" for k, v in seconds.items())
    frames = inputs[0].shape[1]
    return Choice(name, f"fastest here of one network call at {frames} frames: {timings}"), nets[name]


def choose(requested: str, flags: frozenset[str] | None = None) -> Choice:
    """The precision for ``requested`` (:data:`PRECISIONS`) on a CPU with ``flags``."""
    if requested not in PRECISIONS:
        from intergen_phys.errors import ParameterError

        raise ParameterError("precision", f"must be one of {', '.join(PRECISIONS)}, got {requested!r}")
    flags = cpu_flags() if flags is None else flags
    native = sorted(NATIVE_BF16_FLAGS & flags)
    if requested == "bf16":
        if native:
            return Choice("bf16", f"asked for; native on this CPU ({', '.join(native)})")
        return Choice("bf16", "asked for; emulated on this CPU (no AVX512_BF16 or AMX): slower than fp32")
    if requested in ("fp32", "int8"):
        return Choice(requested, "asked for")
    if native:
        return Choice("bf16", f"fastest here: native bf16 ({', '.join(native)})")
    return Choice("fp32", "no native bf16 (int8 is never chosen for you: it costs quality)")


def emulated_bf16_warning(choice: Choice) -> str | None:
    """One line for a user who asked for bf16 on a CPU that emulates it."""
    if choice.precision == "bf16" and "emulated" in choice.reason:
        return ("bf16 is emulated on this CPU (no AVX512_BF16 or AMX): expect it to be several times slower than "
                "fp32; --fast picks the fastest precision this CPU has")
    return None


class _CastModel:
    """Runs a copy of the network in ``dtype`` while the sampler keeps float32 tensors (a copy:
    ``Module.to`` casts in place, and ``auto`` times fp32 on the same model before or after)."""

    def __init__(self, model: torch.nn.Module, dtype: torch.dtype) -> None:
        # Cast outside inference mode, wherever it is called from: a copy cast inside it has
        # inference-tensor weights, on which a call of the small preset took 10x as long (483
        # against 47 ms on AVX512_BF16; ``auto``, which prepares inside it, never chose bf16).
        with torch.inference_mode(False):
            self.model, self.dtype = copy.deepcopy(model).to(dtype), dtype

    def __call__(self, x, t, cond, mask=None):
        mask = None if mask is None else mask.to(self.dtype)
        return self.model(x.to(self.dtype), t, cond.to(self.dtype), mask).float()


def prepare(model: torch.nn.Module, precision: str):
    """The callable network for ``precision`` (``fp32``, ``bf16`` or ``int8``; resolved already)."""
    if precision == "fp32":
        return model
    if precision == "bf16":
        return _CastModel(model, torch.bfloat16)
    if precision == "int8":
        from torch.ao.quantization import quantize_dynamic

        # outside inference mode, as _CastModel casts; torch.ao.quantization announces its move to torchao
        with warnings.catch_warnings(), torch.inference_mode(False):
            warnings.simplefilter("ignore")
            return quantize_dynamic(model, {torch.nn.Linear}, dtype=torch.qint8)
    raise ValueError(f"unresolved precision {precision!r}")


__all__ = ["Choice", "NATIVE_BF16_FLAGS", "PRECISIONS", "candidates", "choose", "cpu_flags",
           "emulated_bf16_warning", "fastest", "prepare", "resolve"]

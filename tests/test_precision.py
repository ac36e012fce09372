"""The fast mode's choice of arithmetic per CPU (sampling/precision.py): both kinds of CPU flags,
no timing (the speed is measured in scripts/bench_sampling.py)."""

import numpy as np
import pytest

from intergen_phys.errors import ParameterError
from intergen_phys.sampling.precision import candidates, choose, cpu_flags, emulated_bf16_warning, fastest

AVX2_LAPTOP = frozenset({"sse4_2", "avx", "avx2", "fma"})
AVX512_SERVER = AVX2_LAPTOP | {"avx512f", "avx512bw", "avx512vl"}
SAPPHIRE_RAPIDS = AVX512_SERVER | {"avx512_bf16", "amx_bf16", "amx_tile"}


@pytest.mark.parametrize("flags, picked", [(AVX2_LAPTOP, "fp32"), (AVX512_SERVER, "fp32"),
                                           (SAPPHIRE_RAPIDS, "bf16"), (AVX2_LAPTOP | {"avx512_bf16"}, "bf16"),
                                           (frozenset({"sse4_2"}), "fp32"), (frozenset(), "fp32")])
def test_auto_picks_bf16_only_where_native_else_fp32_never_int8(flags, picked):
    assert choose("auto", flags).precision == picked


def test_asked_precisions_are_kept_and_emulated_bf16_warns():
    for asked in ("fp32", "int8"):
        assert choose(asked, AVX2_LAPTOP).precision == asked
    emulated = choose("bf16", AVX2_LAPTOP)
    assert emulated.precision == "bf16" and "emulated" in emulated.reason
    assert "slower than fp32" in emulated_bf16_warning(emulated)
    native = choose("bf16", SAPPHIRE_RAPIDS)
    assert "native" in native.reason and emulated_bf16_warning(native) is None
    assert emulated_bf16_warning(choose("auto", AVX2_LAPTOP)) is None
    with pytest.raises(ParameterError, match="precision must be one of"):
        choose("fp16", AVX2_LAPTOP)


def test_cpu_flags_from_cpuinfo_and_the_override(tmp_path, monkeypatch):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nflags\t\t: fpu sse4_2 AVX2 fma\n\nprocessor\t: 1\n")
    monkeypatch.delenv("INTERGEN_PHYS_CPU_FLAGS", raising=False)
    assert cpu_flags(info) == {"fpu", "sse4_2", "avx2", "fma"}
    assert cpu_flags(tmp_path / "missing") == frozenset()
    monkeypatch.setenv("INTERGEN_PHYS_CPU_FLAGS", "avx2 AMX_BF16")
    assert cpu_flags(info) == {"avx2", "amx_bf16"}


def test_auto_tries_only_what_the_cpu_runs_natively_and_keeps_the_fastest():
    import torch

    assert candidates(AVX2_LAPTOP) == candidates(AVX512_SERVER) == ["fp32"]  # int8 costs quality: never auto
    assert candidates(SAPPHIRE_RAPIDS) == ["fp32", "bf16"]
    assert candidates(frozenset({"sse4_2"})) == ["fp32"]
    model = torch.nn.Sequential(torch.nn.Linear(8, 8))
    for int8_seconds, picked in ((0.5, "int8"), (2.0, "fp32")):  # a fake clock: fp32 calls take 1 s
        ticks = iter(np.cumsum([0.0] + [1.0, 0.0] * 3 + [int8_seconds, 0.0] * 3))
        name, seconds, _ = fastest(model, ["fp32", "int8"], (torch.zeros(2, 8),), repeats=3,
                                clock=lambda ticks=ticks: float(next(ticks)))
        assert name == picked and seconds["fp32"] == 1.0 and seconds["int8"] == int8_seconds


def test_a_prepared_network_has_ordinary_weights_wherever_it_is_prepared():
    """bf16 and int8 copies are cast outside inference mode even when prepared inside it (as
    ``fastest`` does): a bf16 copy with inference-tensor weights ran 10x slower on a CPU with
    native bf16, so ``auto`` never chose bf16 there."""
    import torch

    from intergen_phys.sampling.precision import prepare

    model = torch.nn.Sequential(torch.nn.Linear(8, 8))
    with torch.inference_mode():
        bf16 = prepare(model, "bf16")
        int8 = prepare(model, "int8")
        nets = {"bf16": _timed_bf16(model)}
    for net in (bf16.model, nets["bf16"].model):
        assert all(not p.is_inference() and p.dtype == torch.bfloat16 for p in net.parameters())
    assert not any(t.is_inference() for t in int8.state_dict().values() if isinstance(t, torch.Tensor))


def _timed_bf16(model):
    """The bf16 network ``fastest`` hands back, on a model called as the denoiser is ``(x, t, cond)``."""
    import torch

    class Denoiser(torch.nn.Module):
        def __init__(self, inner):
            super().__init__()
            self.inner = inner

        def forward(self, x, t, cond, mask=None):
            return self.inner(x)

    return fastest(Denoiser(model), ["fp32", "bf16"], (torch.zeros(2, 8), torch.zeros(2), torch.zeros(2, 1)),
                   repeats=1)[2]["bf16"]

"""scripts/kernel_paths.py: which forced kernel paths a CPU gets (CI's second parity run)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from kernel_paths import AVX2, SCALAR, cpu_flags, kernel_paths  # noqa: E402

AVX2_CPU = "processor : 0\nflags\t\t: fpu sse4_2 avx fma avx2 bmi2\n"
AVX512_CPU = "processor : 0\nflags\t\t: fpu sse4_2 avx fma avx2 avx512f avx512bw avx512_bf16 amx_tile\n"


def test_an_avx2_cpu_gets_the_scalar_path_and_no_avx2_path():
    paths = kernel_paths(cpu_flags(AVX2_CPU))
    assert list(paths) == ["native", "native-1thread", "scalar"]
    assert paths["native"] == {} and paths["scalar"] == SCALAR
    assert SCALAR["ATEN_CPU_CAPABILITY"] == "default" and SCALAR["MKL_ENABLE_INSTRUCTIONS"] == "SSE4_2"


def test_an_avx512_cpu_also_runs_its_avx2_path():
    paths = kernel_paths(cpu_flags(AVX512_CPU))
    assert paths["avx2"] == AVX2 and AVX2["ATEN_CPU_CAPABILITY"] == "avx2" and AVX2["ONEDNN_MAX_CPU_ISA"] == "AVX2"


def test_unreadable_flags_are_empty():
    assert cpu_flags("processor : 0\n") == set()
    assert "avx2" not in kernel_paths(set())

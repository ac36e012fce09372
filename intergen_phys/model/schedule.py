"""The diffusion schedule of InterGen: cosine betas and the official DDIM respacing (numpy only,
so arguments can be checked before torch loads)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from intergen_phys.errors import ParameterError

NUM_TRAIN_STEPS = 1000
#: The samplers the loop can step with: ``ddim`` (the official one, the default) and ``dpm++2m``
#: (DPM-Solver++(2M) over :meth:`Schedule.log_snr_uniform`).
SOLVERS = ("ddim", "dpm++2m")
#: Each solver's default step count: the official DDIM-50, and the fewest DPM-Solver++(2M) steps
#: measured to match DDIM-50's quality (README "Fewer steps": ``scripts/eval_solvers.py``).
DDIM_STEPS, FAST_STEPS = 50, 10
#: Where a log-SNR-spaced schedule starts: the first timestep of the official 50-step DDIM (above
#: it the cosine schedule's clipped last betas send lambda from -3.5 to -9.9 in 19 steps of pure noise).
LOG_SNR_TOP_TIMESTEP = 980


def cosine_betas(num_steps: int = NUM_TRAIN_STEPS, max_beta: float = 0.999) -> np.ndarray:
    """``betas[i] = min(1 - abar((i+1)/N) / abar(i/N), max_beta)``, ``abar(t) = cos((t+0.008)/1.008 pi/2)^2``."""

    def abar(t: float) -> float:
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

    return np.array([min(1 - abar((i + 1) / num_steps) / abar(i / num_steps), max_beta) for i in range(num_steps)])


def respacable(num_steps: int = NUM_TRAIN_STEPS) -> list[int]:
    """Every DDIM step count the official respacing can give: ``len(range(0, N, stride))``."""
    return sorted({len(range(0, num_steps, stride)) for stride in range(1, num_steps + 1)})


def respaced_timesteps(num_steps: int = NUM_TRAIN_STEPS, sample_steps: int = 50) -> np.ndarray:
    """The kept timesteps of the official ``space_timesteps(N, 'ddimK')`` (an even stride)."""
    for stride in range(1, num_steps + 1):
        if len(range(0, num_steps, stride)) == sample_steps:
            return np.arange(0, num_steps, stride)
    valid = respacable(num_steps)
    below = max((v for v in valid if v < sample_steps), default=None)
    above = min((v for v in valid if v > sample_steps), default=None)
    near = " or ".join(str(v) for v in (below, above) if v is not None)
    run = next((i for i, v in enumerate(valid, start=1) if v != i), len(valid) + 1) - 1
    raise ParameterError("steps", f"{sample_steps} cannot be respaced from {num_steps} training steps: the nearest "
                         f"that can are {near} (all of 1-{run} can, then {', '.join(map(str, valid[run:run + 6]))}, "
                         f"..., {valid[-1]})")


def check_steps(steps: int, solver: str = "ddim") -> None:
    """A step count ``solver`` can sample with: DDIM's must be one the official respacing gives
    (1..1000, :func:`respaced_timesteps`), DPM-Solver++'s any count of its log-SNR schedule."""
    if solver == "ddim":
        if not 1 <= steps <= NUM_TRAIN_STEPS:
            raise ParameterError("steps", f"must be in 1..{NUM_TRAIN_STEPS}, got {steps}")
        respaced_timesteps(sample_steps=steps)
    elif not 1 <= steps <= LOG_SNR_TOP_TIMESTEP + 1:
        raise ParameterError("steps", f"must be in 1..{LOG_SNR_TOP_TIMESTEP + 1} with {solver}, got {steps}")


@dataclass(frozen=True)
class Schedule:
    """Float64 schedule arrays over the kept timesteps (all of them for training)."""

    timesteps: np.ndarray
    alphas_cumprod: np.ndarray
    alphas_cumprod_prev: np.ndarray

    @classmethod
    def build(cls, sample_steps: int | None = None, num_steps: int = NUM_TRAIN_STEPS) -> Schedule:
        full = np.cumprod(1.0 - cosine_betas(num_steps))
        kept = np.arange(num_steps) if sample_steps is None else respaced_timesteps(num_steps, sample_steps)
        return cls.at(kept, full)

    @classmethod
    def at(cls, kept: np.ndarray, full_alphas_cumprod: np.ndarray) -> Schedule:
        """The schedule over the training timesteps ``kept`` (increasing) of the full ``abar``."""
        abar = full_alphas_cumprod[kept]
        return cls(np.asarray(kept), abar, np.append(1.0, abar[:-1]))

    @classmethod
    def log_snr_uniform(cls, sample_steps: int, num_steps: int = NUM_TRAIN_STEPS,
                        top: int = LOG_SNR_TOP_TIMESTEP) -> Schedule:
        """``sample_steps`` training timesteps evenly spaced in log-SNR ``lambda = log(alpha/sigma)``
        from ``top`` (where sampling starts) down to 0, each the nearest timestep the model was
        trained on, kept distinct. The spacing DPM-Solver is built for (Lu et al. 2022, section
        3.3): the official even stride crowds its steps where lambda barely moves and leaves one
        large jump into the clean end, where a second-order update extrapolates furthest (measured
        on a Gaussian whose exact ODE solution is known: ``tests/test_solvers.py``)."""
        if not 1 <= sample_steps <= top + 1:
            raise ParameterError("steps", f"must be in 1..{top + 1} with a log-SNR-spaced schedule, got {sample_steps}")
        full = np.cumprod(1.0 - cosine_betas(num_steps))
        log_snr = 0.5 * (np.log(full[:top + 1]) - np.log1p(-full[:top + 1]))  # decreasing in t
        wanted = np.linspace(log_snr[0], log_snr[top], sample_steps)  # clean end first
        # Nearest timestep: log_snr is decreasing, so search its reverse (increasing).
        rising = log_snr[::-1]
        j = np.clip(np.searchsorted(rising, wanted), 1, top)
        j = np.where(np.abs(rising[j - 1] - wanted) <= np.abs(rising[j] - wanted), j - 1, j)
        kept = top - j if sample_steps > 1 else np.array([top])  # increasing in step order: 0 ... top
        for i in range(1, len(kept)):  # distinct: where the clean end crowds, step up by one
            kept[i] = max(kept[i], kept[i - 1] + 1)
        kept = np.minimum(kept, top - np.arange(len(kept))[::-1])  # and never past top
        return cls.at(kept, full)

    @property
    def betas(self) -> np.ndarray:
        return 1.0 - self.alphas_cumprod / self.alphas_cumprod_prev

    @property
    def posterior_variance(self) -> np.ndarray:
        return self.betas * (1.0 - self.alphas_cumprod_prev) / (1.0 - self.alphas_cumprod)

"""Diffusion for InterGen: cosine schedule, q_sample, respaced DDIM with classifier-free guidance.

The network predicts the clean motion x0 (``START_X``). Numbers follow the official
``models/gaussian_diffusion.py``: float64 schedules, coefficients cast to float32 before
use. Two hooks serve later features: ``x0_hook(x0, step, t) -> x0`` is called on each
(guided) predicted clean motion before the DDIM update (the physics projection plugs in
here), and ``inpaint=(known, mask)`` holds masked parts of x0 at known values at every step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from intergen_phys.errors import IntergenPhysError

NUM_TRAIN_STEPS = 1000
X0Hook = Callable[[torch.Tensor, int, int], torch.Tensor]


def cosine_betas(num_steps: int = NUM_TRAIN_STEPS, max_beta: float = 0.999) -> np.ndarray:
    """``betas[i] = min(1 - abar((i+1)/N) / abar(i/N), max_beta)``, ``abar(t) = cos((t+0.008)/1.008 pi/2)^2``."""

    def abar(t: float) -> float:
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

    return np.array([min(1 - abar((i + 1) / num_steps) / abar(i / num_steps), max_beta) for i in range(num_steps)])


def respaced_timesteps(num_steps: int = NUM_TRAIN_STEPS, sample_steps: int = 50) -> np.ndarray:
    """The kept timesteps of the official ``space_timesteps(N, 'ddimK')`` (an even stride)."""
    for stride in range(1, num_steps):
        if len(range(0, num_steps, stride)) == sample_steps:
            return np.arange(0, num_steps, stride)
    raise IntergenPhysError(f"cannot respace {num_steps} steps to exactly {sample_steps} DDIM steps")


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
        abar = full[kept]
        return cls(kept, abar, np.append(1.0, abar[:-1]))

    @property
    def betas(self) -> np.ndarray:
        return 1.0 - self.alphas_cumprod / self.alphas_cumprod_prev

    @property
    def posterior_variance(self) -> np.ndarray:
        return self.betas * (1.0 - self.alphas_cumprod_prev) / (1.0 - self.alphas_cumprod)


def _coef(values: np.ndarray, index: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    out = torch.from_numpy(values).to(like.device)[index].float()
    return out.reshape(-1, *([1] * (like.ndim - 1)))


def q_sample(x_start: torch.Tensor, t: torch.Tensor, noise: torch.Tensor, schedule: Schedule | None = None) -> torch.Tensor:
    """``sqrt(abar_t) x0 + sqrt(1 - abar_t) noise`` at training timesteps ``t`` (B,)."""
    schedule = schedule or Schedule.build()
    abar = schedule.alphas_cumprod
    return _coef(np.sqrt(abar), t, x_start) * x_start + _coef(np.sqrt(1.0 - abar), t, x_start) * noise


def guided_x0(model, x, t, cond, guidance: float, mask=None) -> torch.Tensor:
    """One batched call on ``[x, x]`` with ``[cond, 0]``; ``s * cond + (1 - s) * uncond``."""
    if guidance == 1.0:
        return model(x, t, cond, mask)
    both = model(
        torch.cat([x, x]), torch.cat([t, t]), torch.cat([cond, torch.zeros_like(cond)]),
        None if mask is None else torch.cat([mask, mask]),
    )
    out_cond, out_uncond = both.chunk(2)
    return guidance * out_cond + (1.0 - guidance) * out_uncond


@torch.inference_mode()
def ddim_sample(
    model,
    cond: torch.Tensor,
    noise: torch.Tensor,
    steps: int = 50,
    guidance: float = 3.5,
    eta: float = 0.0,
    mask: torch.Tensor | None = None,
    x0_hook: X0Hook | None = None,
    inpaint: tuple[torch.Tensor, torch.Tensor] | None = None,
    generator: torch.Generator | None = None,
    progress: bool = False,
) -> torch.Tensor:
    """Respaced DDIM from ``noise`` (B, T, D) to the clean sample (B, T, D).

    ``mask`` (B, T, 2) is the frame mask passed to the network (variable lengths).
    ``x0_hook`` is called as ``x0_hook(x0, step, t)`` with the loop step (``steps-1`` down
    to 0) and model timestep. ``inpaint = (known, where)`` (both (B, T, D); ``where`` 1 to
    hold) replaces the predicted x0 at ``where`` by ``known`` before every update. ``eta > 0``
    draws fresh noise from ``generator``. Returns the final step's x0 (which equals the
    final sample for the last step, as in the official loop).
    """
    schedule = Schedule.build(steps)
    abar, abar_prev = schedule.alphas_cumprod, schedule.alphas_cumprod_prev
    sqrt_recip = np.sqrt(1.0 / abar)
    sqrt_recipm1 = np.sqrt(1.0 / abar - 1.0)
    x = noise
    x0 = noise
    loop = range(steps - 1, -1, -1)
    for k in tqdm(loop, desc="DDIM", leave=False) if progress else loop:
        t_model = int(schedule.timesteps[k])
        t = torch.full((x.shape[0],), t_model, dtype=torch.long, device=x.device)
        idx = torch.full((x.shape[0],), k, dtype=torch.long)
        x0 = guided_x0(model, x, t, cond, guidance, mask)
        if inpaint is not None:
            known, where = inpaint
            x0 = where * known + (1 - where) * x0
        if x0_hook is not None:
            x0 = x0_hook(x0, k, t_model)
        eps = (_coef(sqrt_recip, idx, x) * x - x0) / _coef(sqrt_recipm1, idx, x)
        a, a_prev = _coef(abar, idx, x), _coef(abar_prev, idx, x)
        sigma = eta * torch.sqrt((1 - a_prev) / (1 - a)) * torch.sqrt(1 - a / a_prev)
        x = x0 * torch.sqrt(a_prev) + torch.sqrt(1 - a_prev - sigma**2) * eps
        if eta > 0 and k > 0:
            x = x + sigma * torch.randn(x.shape, generator=generator, device=x.device, dtype=x.dtype)
    return x0

"""Diffusion for InterGen: ``q_sample`` and the pure solver steps over the respaced schedule (the
schedule: :mod:`.schedule`).

The network predicts the clean motion x0 (``START_X``). Numbers follow the official
``models/gaussian_diffusion.py``: float64 schedules, coefficients cast to float32 before
use. As in diffusers' schedulers, the step is separate from the loop: the sampling loop
(:mod:`intergen_phys.sampling.loop`) calls the network, edits its predicted x0 (inpainting,
controls, physics projection) and hands it to a step: :func:`ddim_step` (the official sampler) or
:func:`dpmpp_2m_step` (DPM-Solver++(2M), the same trained model in fewer steps).
"""

from __future__ import annotations

import numpy as np
import torch

from intergen_phys.model.schedule import NUM_TRAIN_STEPS, SOLVERS, Schedule, cosine_betas, respaced_timesteps

__all__ = ["NUM_TRAIN_STEPS", "SOLVERS", "Schedule", "cosine_betas", "ddim_step", "dpmpp_2m_step", "q_sample",
           "respaced_timesteps"]

def _coef(values: np.ndarray, index: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    out = torch.from_numpy(values).to(like.device)[index].float()
    return out.reshape(-1, *([1] * (like.ndim - 1)))


def q_sample(x_start: torch.Tensor, t: torch.Tensor, noise: torch.Tensor,
             schedule: Schedule | None = None) -> torch.Tensor:
    """``sqrt(abar_t) x0 + sqrt(1 - abar_t) noise`` at training timesteps ``t`` (B,)."""
    schedule = schedule or Schedule.build()
    abar = schedule.alphas_cumprod
    return _coef(np.sqrt(abar), t, x_start) * x_start + _coef(np.sqrt(1.0 - abar), t, x_start) * noise


def ddim_step(schedule: Schedule, k: int, x_t: torch.Tensor, x0: torch.Tensor, eta: float = 0.0,
              generator: torch.Generator | None = None) -> torch.Tensor:
    """One DDIM update from ``x_t`` at respaced step ``k`` to step ``k - 1``, given the clean
    sample ``x0`` predicted for ``x_t``: ``x_prev = sqrt(abar_prev) x0 + sqrt(1 - abar_prev - sigma^2) eps``
    (+ ``sigma`` fresh noise from ``generator`` when ``eta > 0`` and ``k > 0``). Pure: no model,
    the official arithmetic (float64 schedule, coefficients cast to float32)."""
    abar, abar_prev = schedule.alphas_cumprod, schedule.alphas_cumprod_prev
    idx = torch.full((x_t.shape[0],), k, dtype=torch.long)
    eps = (_coef(np.sqrt(1.0 / abar), idx, x_t) * x_t - x0) / _coef(np.sqrt(1.0 / abar - 1.0), idx, x_t)
    a, a_prev = _coef(abar, idx, x_t), _coef(abar_prev, idx, x_t)
    sigma = eta * torch.sqrt((1 - a_prev) / (1 - a)) * torch.sqrt(1 - a / a_prev)
    x_prev = x0 * torch.sqrt(a_prev) + torch.sqrt(1 - a_prev - sigma**2) * eps
    if eta > 0 and k > 0:
        x_prev = x_prev + sigma * torch.randn(x_t.shape, generator=generator, device=x_t.device, dtype=x_t.dtype)
    return x_prev


def _log_snr_half(abar: float) -> float:
    """``lambda = log(alpha / sigma)`` of a cumulative alpha ``abar`` (``alpha = sqrt(abar)``)."""
    return 0.5 * (float(np.log(abar)) - float(np.log1p(-abar)))


#: What :func:`dpmpp_2m_step` carries to the next step: the x0 it used and the step's log-SNR gap ``h``.
SolverHistory = tuple[torch.Tensor, float]


def dpmpp_2m_step(schedule: Schedule, k: int, x_t: torch.Tensor, x0: torch.Tensor,
                  previous: SolverHistory | None) -> tuple[torch.Tensor, SolverHistory]:
    """One DPM-Solver++(2M) update (Lu et al. 2022, "DPM-Solver++", Algorithm 2: data prediction,
    multistep, second order) from respaced step ``k`` to ``k - 1``, given the (guided, possibly
    edited) clean sample ``x0`` predicted for ``x_t``.

    With ``lambda = log(alpha/sigma)``, ``h = lambda_prev - lambda_k``:
    ``x_prev = (sigma_prev / sigma_k) x_t + alpha_prev (1 - e^-h) D``, where ``D = x0`` on the first
    step (``previous`` None: exactly the DDIM step with eta 0) and otherwise
    ``D = (1 + 1/(2r)) x0 - 1/(2r) x0_before`` with ``r = h_before / h`` from ``previous``. The step
    into the clean end of the schedule (``abar_prev = 1``, sigma 0) returns ``x0`` itself, as DDIM's
    does. Returns ``(x_prev, history)`` for the next call. Coefficients in float64, cast to the
    tensor's dtype as the official DDIM arithmetic does.
    """
    abar, abar_prev = float(schedule.alphas_cumprod[k]), float(schedule.alphas_cumprod_prev[k])
    if abar_prev >= 1.0:
        return x0, (x0, float("inf"))
    h = _log_snr_half(abar_prev) - _log_snr_half(abar)
    if previous is None or not np.isfinite(previous[1]):
        direction = x0
    else:
        x0_before, h_before = previous
        half_inverse_ratio = 0.5 * h / h_before  # 1 / (2 r)
        direction = (1.0 + half_inverse_ratio) * x0 - half_inverse_ratio * x0_before
    keep = float(np.sqrt((1.0 - abar_prev) / (1.0 - abar)))
    towards = float(np.sqrt(abar_prev) * -np.expm1(-h))
    return keep * x_t + towards * direction, (x0, h)

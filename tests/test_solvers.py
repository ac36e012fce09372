"""The sampling solvers: DDIM (official) and DPM-Solver++(2M) over a log-SNR-spaced schedule.

The accuracy test uses data whose probability-flow ODE is solved exactly: x0 ~ N(mu, s^2) per
dimension, whose denoiser is ``E[x0 | x_t] = mu + alpha s^2 / (alpha^2 s^2 + sigma^2) (x_t - alpha mu)``
and whose ODE maps ``x_T = alpha_T mu + sqrt(alpha_T^2 s^2 + sigma_T^2) z`` to ``mu + s z``.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from intergen_phys.errors import ParameterError
from intergen_phys.model.diffusion import Schedule, ddim_step, dpmpp_2m_step
from intergen_phys.model.schedule import LOG_SNR_TOP_TIMESTEP
from intergen_phys.sampling.loop import ddim_loop

FULL = Schedule.build().alphas_cumprod


def _gaussian_model(mu: float, s: float):
    def model(x, t, cond, mask=None):
        a = float(FULL[int(t[0])])
        return mu + a**0.5 * s**2 / (a * s**2 + 1 - a) * (x - a**0.5 * mu)
    return model


def _ode_error(solver: str, steps: int, mu: float, s: float) -> float:
    """Largest distance of the sampled x0 from the exact ODE solution, same z for every run."""
    z = torch.randn(4, 64, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    schedule = Schedule.build(steps) if solver == "ddim" else Schedule.log_snr_uniform(steps)
    a_top = float(schedule.alphas_cumprod[-1])
    x_top = (a_top**0.5 * mu + (a_top * s**2 + 1 - a_top) ** 0.5 * z).float()
    out = ddim_loop(_gaussian_model(mu, s), torch.zeros(4, 1), x_top, steps=steps, guidance=1.0, solver=solver)
    return float((out.double() - (mu + s * z)).abs().max())


def test_first_dpm_step_is_the_ddim_step():
    schedule = Schedule.build(50)
    x_t, x0 = torch.randn(3, 7), torch.randn(3, 7)
    for k in (49, 30, 2):
        ddim = ddim_step(schedule, k, x_t, x0)
        dpm, (kept, h) = dpmpp_2m_step(schedule, k, x_t, x0, None)
        assert torch.allclose(dpm, ddim, atol=1e-5, rtol=1e-5)
        assert kept is x0 and h > 0
    # into the clean end (abar_prev = 1) both return x0 itself
    assert torch.equal(dpmpp_2m_step(schedule, 0, x_t, x0, None)[0], x0)


def test_second_order_step_uses_the_previous_x0():
    schedule = Schedule.log_snr_uniform(10)
    x_t, x0, before = torch.randn(2, 5), torch.randn(2, 5), torch.randn(2, 5)
    _, (_, h_before) = dpmpp_2m_step(schedule, 6, x_t, before, None)
    first, (_, h) = dpmpp_2m_step(schedule, 5, x_t, x0, None)
    second, _ = dpmpp_2m_step(schedule, 5, x_t, x0, (before, h_before))
    # the update is linear in D: the second-order one differs by coef * (D - x0) = coef * h/(2 h_before) (x0 - before)
    abar_prev = float(schedule.alphas_cumprod_prev[5])
    coef = abar_prev**0.5 * -np.expm1(-h)
    assert torch.allclose(second - first, float(coef * 0.5 * h / h_before) * (x0 - before), atol=1e-5)


@pytest.mark.parametrize(("mu", "s"), [(2.0, 0.3), (0.5, 1.0), (0.0, 0.1)])
def test_dpm_solver_at_10_steps_beats_ddim_at_50_on_an_exact_ode(mu, s):
    dpm10, ddim10, ddim50 = (_ode_error("dpm++2m", 10, mu, s), _ode_error("ddim", 10, mu, s),
                             _ode_error("ddim", 50, mu, s))
    assert dpm10 < 0.5 * ddim10
    assert dpm10 < 1.8 * ddim50  # ten network calls where DDIM needs fifty, at about its error
    assert _ode_error("dpm++2m", 25, mu, s) < 0.6 * dpm10  # converges with steps


def test_log_snr_schedule_is_distinct_increasing_and_starts_at_the_top():
    full = np.cumprod(1 - np.asarray(Schedule.build().betas))
    log_snr = 0.5 * (np.log(full) - np.log1p(-full))
    for steps in (1, 2, 10, 25, 50, 200, LOG_SNR_TOP_TIMESTEP + 1):
        kept = Schedule.log_snr_uniform(steps).timesteps
        assert len(kept) == steps and kept[-1] == LOG_SNR_TOP_TIMESTEP
        assert (np.diff(kept) > 0).all() and kept.min() >= 0
        if steps > 1:
            assert kept[0] == 0
    gaps = np.diff(log_snr[Schedule.log_snr_uniform(10).timesteps])
    assert np.ptp(gaps) < 0.15 * abs(gaps.mean())  # even in lambda, up to integer timesteps
    with pytest.raises(ParameterError, match="steps"):
        Schedule.log_snr_uniform(LOG_SNR_TOP_TIMESTEP + 2)


def test_solver_arguments_are_checked():
    with pytest.raises(ParameterError, match="solver"):
        ddim_loop(_gaussian_model(0, 1), torch.zeros(1, 1), torch.zeros(1, 3), steps=2, solver="euler")
    with pytest.raises(ParameterError, match="eta"):
        ddim_loop(_gaussian_model(0, 1), torch.zeros(1, 1), torch.zeros(1, 3), steps=2, solver="dpm++2m", eta=0.5)

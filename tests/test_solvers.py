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


@pytest.mark.parametrize("solver,eta", [("ddim", 0.0), ("ddim", 0.5), ("dpm++2m", 0.0)])
def test_the_unprojected_chain_is_the_sample_without_projection(solver, eta):
    """From the first projected step on, the loop carries on the chain without projection beside
    the projected one: what it hands over at each step is, bit for bit, that step's x0 of a run
    without projection (the same fresh noise where eta > 0), and the projected run is unchanged by
    it."""
    model = _gaussian_model(0.3, 0.8)
    x_top = torch.randn(2, 6, generator=torch.Generator().manual_seed(1))

    def projection(x0, k, t):  # a projection that moves x0 at its steps (k <= 2)
        return x0 + 0.25 if k <= 2 else x0

    def run(projected, handed=None):
        generator = torch.Generator().manual_seed(5)
        seen = []

        def spy(x0, k, t):  # what the loop's own x0 is at each step, before any projection
            seen.append((k, x0.clone()))
            return projection(x0, k, t) if projected else x0
        out = ddim_loop(model, torch.zeros(2, 1), x_top, steps=6, guidance=1.0, eta=eta, solver=solver,
                        generator=generator, projection=spy,
                        unprojected_from=None if handed is None else 2,
                        unprojected=None if handed is None else lambda x0, k: handed.append((k, x0.clone())))
        return out, dict(seen)

    plain, plain_steps = run(projected=False)
    alone, _ = run(projected=True)
    handed = []
    both, projected_steps = run(projected=True, handed=handed)
    assert [k for k, _ in handed] == [2, 1, 0]
    for k, x0 in handed:
        assert torch.equal(x0, plain_steps[k])
    assert torch.equal(handed[-1][1], plain)  # the last one is the sample without projection
    assert torch.equal(both, alone)  # the projected chain does not see the other one
    assert not torch.equal(projected_steps[0], plain_steps[0])
    with pytest.raises(ParameterError, match="unprojected"):
        ddim_loop(model, torch.zeros(2, 1), x_top, steps=2, guidance=1.0, unprojected_from=1)

"""The sampling loop: respaced DDIM (or DPM-Solver++(2M)) with classifier-free guidance, and where
controls and the physics projection act on the predicted clean motion.

Each step, in this order::

    x0 = guided_x0(network, x_t, t, cond, guidance)   # the network, both branches in one batch
    x0 = hold(x0, known, where)                        # inpainting: known values held
    x0 = edit(x0, k, t)                                # controls (trajectories, keyframes, ...)
    x0 = projection(x0, k, t)                          # physics projection toward plausibility
    x0 = hold(x0, known, where)                        # where it moved x0: the held values again
    x_t = ddim_step(schedule, k, x_t, x0)              # the pure DDIM update (or dpmpp_2m_step)

What the user fixed the projection must not move: the held values (a given partner, the frames a
long sequence's window takes over from the previous one) are held again after it, and the
projection itself leaves those frames and the keyframes where they are
(:class:`~intergen_phys.sampling.physics_hook.ProjectionHook`, ``fixed``).

**The unprojected chain**: where the projection asks for it (``unprojected_from``), the loop
also carries on, from that step, the chain without the projection (the same noise and edits, its
own network calls of the same batch size, so that it is the sample the same seed gives without
projection, bit for bit) and hands its x0 to ``unprojected(x0, k)`` before each projection from
then on: the sampling finish bounds its feet by that sample's (a foot must not pop beyond what the
sample without projection does). It costs the network calls of the steps it runs
(``unprojected_from + 1`` of ``steps``: 4 of 50 for the default ``end4``).

Steps are counted ``k = steps-1`` (first, most noise) down to 0 (last); ``t`` is the model
timestep of step ``k``. The loop returns the last step's x0, which equals the final sample
for the last step, as in the official loop.

``solver="dpm++2m"`` replaces the DDIM update by DPM-Solver++(2M)
(:func:`~intergen_phys.model.diffusion.dpmpp_2m_step`): the same network calls, the same edits of
x0, a second-order update over timesteps spaced evenly in log-SNR
(:meth:`~intergen_phys.model.schedule.Schedule.log_snr_uniform`) that reaches DDIM-50's quality in
fewer steps (README "Fewer steps").
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager

import torch
from tqdm import tqdm

from intergen_phys.errors import ParameterError
from intergen_phys.model.diffusion import SOLVERS, Schedule, ddim_step, dpmpp_2m_step

#: ``edit(x0, k, t) -> x0``: a change of the predicted clean motion at step ``k`` (model timestep ``t``).
X0Edit = Callable[[torch.Tensor, int, int], torch.Tensor]


def guided_x0(model, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor, guidance: float,
              mask: torch.Tensor | None = None) -> torch.Tensor:
    """Classifier-free guidance: one batched call on ``[x, x]`` with ``[cond, 0]``, then
    ``s * cond + (1 - s) * uncond`` (one plain call when ``guidance == 1``)."""
    if guidance == 1.0:
        return model(x, t, cond, mask)
    both = model(
        torch.cat([x, x]), torch.cat([t, t]), torch.cat([cond, torch.zeros_like(cond)]),
        None if mask is None else torch.cat([mask, mask]),
    )
    out_cond, out_uncond = both.chunk(2)
    return guidance * out_cond + (1.0 - guidance) * out_uncond


def hold(x0: torch.Tensor, known: torch.Tensor, where: torch.Tensor) -> torch.Tensor:
    """``x0`` with the entries where ``where`` is 1 replaced by ``known`` (all ``(B, T, D)``)."""
    return where * known + (1 - where) * x0


@torch.inference_mode()
def ddim_loop(
    model,
    cond: torch.Tensor,
    noise: torch.Tensor,
    steps: int = 50,
    guidance: float = 3.5,
    eta: float = 0.0,
    mask: torch.Tensor | None = None,
    inpaint: tuple[torch.Tensor, torch.Tensor] | None = None,
    edit: X0Edit | None = None,
    projection: X0Edit | None = None,
    generator: torch.Generator | None = None,
    progress: bool = False,
    solver: str = "ddim",
    unprojected_from: int | None = None,
    unprojected: Callable[[torch.Tensor, int], None] | None = None,
) -> torch.Tensor:
    """Respaced DDIM (or ``solver="dpm++2m"``) from ``noise`` (B, T, D) to the clean sample (B, T, D).

    ``mask`` (B, T, 2) is the frame mask passed to the network (variable lengths);
    ``inpaint = (known, where)`` (both (B, T, D), ``where`` 1 to hold); ``edit`` and
    ``projection`` are called as ``f(x0, k, t)`` (see the module docstring); ``eta > 0``
    draws fresh noise from ``generator`` (DDIM only: DPM-Solver++ solves the deterministic ODE).
    ``unprojected_from`` (a step ``k``) and ``unprojected(x0, k)``: the unprojected chain from
    that step on, its x0 handed over before each projection (see the module docstring).
    """
    check_solver(solver, eta)
    if (unprojected_from is None) != (unprojected is None):
        raise ParameterError("unprojected", "unprojected_from and unprojected are given together or not at all")
    # DDIM steps over the official even respacing; DPM-Solver++ over timesteps even in log-SNR.
    schedule = Schedule.build(steps) if solver == "ddim" else Schedule.log_snr_uniform(steps)
    x = x0 = noise
    history = None
    # The unprojected chain's x_t and solver history, once it has forked from the projected one.
    plain_x: torch.Tensor | None = None
    plain_history = None
    loop = range(steps - 1, -1, -1)
    for k in tqdm(loop, desc="DDIM" if solver == "ddim" else "DPM-Solver++", leave=False) if progress else loop:
        t_model = int(schedule.timesteps[k])
        t = torch.full((x.shape[0],), t_model, dtype=torch.long, device=x.device)
        if projection is not None and unprojected is not None and k <= unprojected_from and plain_x is None:
            plain_x, plain_history = x, history  # the two chains are one until the first projection
        if plain_x is not None:
            # A call of its own, as the sample without projection makes it (the same batch size).
            plain_x0 = _clean_x0(model, plain_x, t, cond, guidance, mask, inpaint, edit, k, t_model)
            unprojected(plain_x0, k)
        x0 = _clean_x0(model, x, t, cond, guidance, mask, inpaint, edit, k, t_model)
        if projection is not None:
            projected = projection(x0, k, t_model)
            if projected is not x0 and inpaint is not None:  # the projection moved x0: held values back
                projected = hold(projected, *inpaint)
            x0 = projected
        if plain_x is not None:
            with _draws_undone(generator, x.device):  # the same fresh noise (eta > 0) for both chains
                plain_x, plain_history = _update(schedule, k, plain_x, plain_x0, plain_history, solver, eta, generator)
        x, history = _update(schedule, k, x, x0, history, solver, eta, generator)
    return x0


def _clean_x0(model, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor, guidance: float,
              mask: torch.Tensor | None, inpaint: tuple[torch.Tensor, torch.Tensor] | None,
              edit: X0Edit | None, k: int, t_model: int) -> torch.Tensor:
    """The guided x0 of ``x`` at step ``k`` with the held values and the controls' edit applied."""
    x0 = guided_x0(model, x, t, cond, guidance, mask)
    if inpaint is not None:
        x0 = hold(x0, *inpaint)
    if edit is not None:
        x0 = edit(x0, k, t_model)
    return x0


def _update(schedule: Schedule, k: int, x: torch.Tensor, x0: torch.Tensor, history, solver: str, eta: float,
            generator: torch.Generator | None) -> tuple[torch.Tensor, object]:
    """The solver's step from ``x`` at step ``k`` given ``x0``: the next ``x`` and the solver's history."""
    if solver == "ddim":
        return ddim_step(schedule, k, x, x0, eta, generator), history
    return dpmpp_2m_step(schedule, k, x, x0, history)


@contextmanager
def _draws_undone(generator: torch.Generator | None, device: torch.device):
    """Random draws made inside are drawn again after it: ``generator``'s state (or, without one,
    the default generators' of the CPU and ``device``) is put back on leaving."""
    if generator is not None:
        state = generator.get_state()
        try:
            yield
        finally:
            generator.set_state(state)
    else:
        with torch.random.fork_rng(devices=[device] if device.type == "cuda" else []):
            yield


def check_solver(solver: str, eta: float = 0.0) -> None:
    """``solver`` is one of :data:`~intergen_phys.model.diffusion.SOLVERS`; ``eta > 0`` is DDIM's alone."""
    if solver not in SOLVERS:
        raise ParameterError("solver", f"must be one of {', '.join(SOLVERS)}, got {solver!r}")
    if eta > 0 and solver != "ddim":
        raise ParameterError("eta", f"stochastic sampling (eta {eta}) is DDIM's; {solver} solves the ODE (eta 0)")

"""The InterGen model: cooperative denoiser, diffusion (schedule, DDIM, CFG), losses."""

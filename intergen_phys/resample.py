"""Frame-rate conversion of joint trajectories with an anti-aliasing filter."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from scipy.signal import resample_poly


def resample_frames(x: np.ndarray, fps_in: float, fps_out: float, axis: int = 0) -> np.ndarray:
    """Resample ``x`` along ``axis`` from ``fps_in`` to ``fps_out``.

    Polyphase resampling (``scipy.signal.resample_poly``: a Kaiser-windowed low-pass FIR
    at the lower Nyquist rate, so 120 -> 30 fps does not alias). The ends are padded by
    the line through the end samples, not zeros, so the first and last frames keep their
    positions. Output length is ``ceil(n * fps_out / fps_in)``; frame 0 stays at time 0.
    """
    if fps_in == fps_out:
        return np.array(x, copy=True)
    ratio = Fraction(fps_out / fps_in).limit_denominator(1000)
    return resample_poly(np.asarray(x, dtype=np.float64), ratio.numerator, ratio.denominator, axis=axis, padtype="line")

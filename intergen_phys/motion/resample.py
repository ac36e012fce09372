"""Frame-rate conversion of joint trajectories with an anti-aliasing filter."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

#: resample_poly's default FIR spans 10 * max(up, down) input samples on each side.
_FILTER_HALF_WIDTH = 10


def resample_frames(x: np.ndarray, fps_in: float, fps_out: float, axis: int = 0) -> np.ndarray:
    """Resample ``x`` along ``axis`` from ``fps_in`` to ``fps_out``.

    Polyphase resampling (``scipy.signal.resample_poly``: a Kaiser-windowed low-pass FIR at
    the lower Nyquist rate, so 120 -> 30 fps does not alias). The ends are extended by odd
    reflection (``2 x[0] - x[k]``), which keeps the end values and slopes: with zero or
    constant padding a foot planted in the first frame of a clip comes out centimetres above
    the floor. Output length ``ceil(n * fps_out / fps_in)``; output frame 0 is at time 0.
    """
    if fps_in == fps_out:
        return np.array(x, copy=True)
    ratio = Fraction(fps_out / fps_in).limit_denominator(1000)
    up, down = ratio.numerator, ratio.denominator
    data = np.moveaxis(np.asarray(x, dtype=np.float64), axis, 0)
    length = data.shape[0]
    # Pad by a whole number of output periods (k * down input samples -> k * up outputs).
    k = min(-(-_FILTER_HALF_WIDTH * max(up, down) // down), (length - 1) // down)
    pad = k * down
    if pad > 0:
        left = 2 * data[:1] - data[1 : pad + 1][::-1]
        right = 2 * data[-1:] - data[-pad - 1 : -1][::-1]
        data = np.concatenate([left, data, right])
    # imported here: scipy.signal takes a second to import, and every command imports this module
    # (through ``convert``), while only a conversion that changes the frame rate needs it
    from scipy.signal import resample_poly

    out = resample_poly(data, up, down, axis=0, padtype="line")
    out_length = -(-length * up // down)
    return np.moveaxis(out[k * up : k * up + out_length], 0, axis)

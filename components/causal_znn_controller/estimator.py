"""Rates from sampled signals: backward differences and an optional causal low-pass.

All functions act elementwise on 1-D float arrays; step lengths are in s.

- ``backward_difference(x0, x1, h1) = (x0 - x1) / h1``: the mean rate over
  ``[t1, t0]`` (``h1 = t0 - t1``); exact for a degree-1 signal, and for degree 2 it is the
  derivative at the interval's midpoint ``t0 - h1/2`` (a lag of half a step).
- ``second_difference(x0, x1, x2, h1, h2) = 2 ((x0 - x1)/h1 - (x1 - x2)/h2) / (h1 + h2)``:
  exact for degree 2 at any spacing; for a constant step it is the central second
  difference at ``t1`` (a lag of one step), exact there up to degree 3.
- The low-pass is a Butterworth filter designed by ``scipy.signal.butter`` as second-order
  sections for the sample rate ``1/h``, run one sample at a time by ``scipy.signal.sosfilt``
  with its delay-line state ``zi`` (shape ``(sections, 2, n)``) passed in and returned, so
  the caller keeps it in its explicit state. ``lowpass_start`` sets ``zi`` to the steady
  state of a constant input ``x0`` (``sosfilt_zi``), so the filter starts without a
  transient from 0.
"""

from __future__ import annotations

import functools

import numpy as np


def _signal():
    """scipy.signal, imported on first use: only a run with a filter pays its import."""
    from scipy import signal

    return signal


def backward_difference(x0: np.ndarray, x1: np.ndarray, h1: float) -> np.ndarray:
    """Mean rate over the last interval, (x0 - x1) / h1."""
    return (x0 - x1) / h1


def second_difference(x0: np.ndarray, x1: np.ndarray, x2: np.ndarray, h1: float,
                      h2: float) -> np.ndarray:
    """Second derivative from three samples at t0 > t1 > t2 (h1 = t0 - t1, h2 = t1 - t2)."""
    return 2.0 * ((x0 - x1) / h1 - (x1 - x2) / h2) / (h1 + h2)


@functools.lru_cache(maxsize=32)
def _sos(cutoff_hz: float, order: int, h: float) -> np.ndarray:
    return _signal().butter(order, cutoff_hz, btype="lowpass", output="sos", fs=1.0 / h)


def lowpass_sos(cutoff_hz: float, order: int, h: float) -> np.ndarray:
    """Butterworth low-pass, ``order`` poles, -3 dB at ``cutoff_hz`` (Hz), for a sample
    period ``h`` (s); needs ``0 < cutoff_hz < 1/(2h)``. Second-order sections."""
    if not 0 < cutoff_hz < 0.5 / h:
        raise ValueError(f"filter cutoff {cutoff_hz!r} Hz must lie in (0, {0.5 / h:g}) Hz, "
                         f"below the Nyquist frequency of the step h = {h!r} s")
    return _sos(float(cutoff_hz), int(order), float(h)).copy()  # the cached one stays intact


def lowpass_start(sos: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """Filter state for a signal that has been constant at ``x0`` forever."""
    return _signal().sosfilt_zi(sos)[:, :, None] * np.asarray(x0, dtype=float)[None, None, :]


def lowpass_step(sos: np.ndarray, zi: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One sample through the filter: (filtered sample, new state); ``zi`` is not changed."""
    y, zf = _signal().sosfilt(sos, np.asarray(x, dtype=float)[None, :], axis=0, zi=zi)
    return y[0], zf

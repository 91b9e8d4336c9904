"""Gamut mapping of scene-linear colours by chroma reduction in OkLCh (CSS Color 4 §13.2, the binary search
with a just-noticeable-difference clip), vectorised: lightness and hue are kept, chroma is lowered until the
colour is inside the RGB cube [0, peak]³ or within JND (ΔE_OK 0.02) of its clipped self.

One change from CSS: the search runs to a chroma resolution of EPSILON = 1e-10 instead of 1e-4, so that the
mapped colour is a smooth function of the unmapped one (CSS's coarse steps make a staircase over time, which
no few keys could follow); the two results differ by less than 1e-4 in chroma.

`peak` is the cube's top: 1 for reflectances (material colours), the brightest keyed channel for emission
and light colours, which scene-linear RGB lets exceed 1.
"""
from __future__ import annotations

import numpy as np

from .spaces import from_polar, linear_to_oklab, oklab_to_linear, to_polar

JND = 0.02
"""ΔE_OK below which CSS Color 4 clips instead of reducing chroma further."""
EPSILON = 1e-10
"""Chroma resolution of the binary search (CSS Color 4 uses 1e-4; see the module doc)."""
IN_GAMUT = 1e-9
"""Slack of the in-gamut test (round-off of the Oklab round trip)."""


def in_gamut(rgb: np.ndarray, peak: float = 1.0) -> np.ndarray:
    """Whether each colour lies in the cube [0, peak]³ (to IN_GAMUT)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    return ((rgb >= -IN_GAMUT) & (rgb <= peak + IN_GAMUT)).all(axis=-1)


def _clip(rgb: np.ndarray, peak: float) -> np.ndarray:
    return np.clip(rgb, 0.0, peak)


def gamut_map(rgb, peak: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Colours (n, 3) mapped into [0, peak]³ by CSS Color 4's OkLCh chroma reduction; also which were mapped.

    Lightness at or above the peak white's maps to that white, at or below 0 to black (as CSS does).
    """
    rgb = np.array(rgb, dtype=np.float64).reshape(-1, 3)
    if not (np.isfinite(peak) and peak > 0):
        raise ValueError(f"the gamut's peak must be positive and finite, got {peak}")
    out = rgb.copy()
    todo = ~in_gamut(rgb, peak)
    if not todo.any():
        return out, todo
    lch = to_polar(linear_to_oklab(rgb[todo]))
    white_l = np.cbrt(peak)
    result = np.empty_like(rgb[todo])
    bright, dark = lch[:, 0] >= white_l, lch[:, 0] <= 0.0
    result[bright] = peak
    result[dark] = 0.0
    rest = ~(bright | dark)
    result[rest] = _reduce_chroma(lch[rest], peak)
    out[todo] = result
    return out, todo


def _delta(a_lch: np.ndarray, b_rgb: np.ndarray) -> np.ndarray:
    """ΔE_OK between OkLCh colours and linear RGB colours."""
    return np.linalg.norm(from_polar(a_lch) - linear_to_oklab(b_rgb), axis=-1)


def _reduce_chroma(lch: np.ndarray, peak: float) -> np.ndarray:
    """CSS Color 4's binary search on chroma, run on every colour at once (each keeps its own bracket)."""
    current = lch.copy()
    clipped = _clip(oklab_to_linear(from_polar(current)), peak)
    done = _delta(current, clipped) < JND
    result = clipped.copy()
    low = np.zeros(len(lch))
    high = lch[:, 1].copy()
    low_in_gamut = np.ones(len(lch), dtype=bool)
    while True:
        active = ~done & (high - low > EPSILON)
        if not active.any():
            break
        chroma = 0.5 * (low + high)
        current[:, 1] = np.where(active, chroma, current[:, 1])
        rgb = oklab_to_linear(from_polar(current))
        inside = active & low_in_gamut & in_gamut(rgb, peak)
        low = np.where(inside, chroma, low)
        result[inside] = rgb[inside]
        out = active & ~inside
        clipped = _clip(rgb, peak)
        e = _delta(current, clipped)
        near = out & (e < JND)
        stop = near & (JND - e < EPSILON)
        result[out] = clipped[out]
        done |= stop
        soft = near & ~stop
        low_in_gamut &= ~soft
        low = np.where(soft, chroma, low)
        high = np.where(out & ~near, chroma, high)
    return np.clip(result, 0.0, peak)

"""Gamut mapping of scene-linear colours by chroma reduction in OkLCh (CSS Color 4 §13.2, the binary search
with a just-noticeable-difference clip), vectorised: lightness and hue are kept, chroma is lowered until the
colour is inside the RGB cube [0, peak]³ or within JND (ΔE_OK 0.02) of its clipped self.

One change from CSS: the chroma where the clipped colour is just JND away (what CSS's binary search converges
to) is found to EPSILON = 1e-10 by regula falsi (Illinois) instead of bisection to 1e-4, so that the mapped colour
is a smooth function of the unmapped one (CSS's coarse steps make a staircase over time, which no few keys could
follow); the two results differ by less than 1e-4 in chroma.

`peak` is the cube's top: 1 for reflectances (material colours), the brightest keyed channel for emission
and light colours, which scene-linear RGB lets exceed 1.
"""
from __future__ import annotations

import numpy as np

from .spaces import from_polar, linear_to_oklab, oklab_to_linear, to_polar

JND = 0.02
"""ΔE_OK below which CSS Color 4 clips instead of reducing chroma further."""
EPSILON = 1e-10
"""Chroma resolution of the search (CSS Color 4's binary search stops at 1e-4; see the module doc)."""
MAX_STEPS = 60
"""Most steps of the root search (it converges in about 10)."""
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
    """The chroma at which the clipped colour is JND from the unclipped one (what CSS Color 4's binary search
    converges to: below the gamut's edge the difference is 0), found by the Illinois variant of regula falsi
    on every colour at once; already within JND at full chroma: the clipped colour."""
    def excess(chroma: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        current = lch[rows].copy()
        current[:, 1] = chroma
        clipped = _clip(oklab_to_linear(from_polar(current)), peak)
        return _delta(current, clipped) - JND, clipped

    rows = np.arange(len(lch))
    fb, result = excess(lch[:, 1], rows)
    todo = np.flatnonzero(fb >= 0.0)
    a, fa = np.zeros(len(todo)), np.full(len(todo), -JND)
    b, fb = lch[todo, 1].copy(), fb[todo]
    for _ in range(MAX_STEPS):
        if not len(todo):
            break
        c = b - fb * (b - a) / (fb - fa)
        fc, clipped = excess(c, todo)
        result[todo] = clipped
        flip = fc * fb < 0.0
        a, fa = np.where(flip, b, a), np.where(flip, fb, 0.5 * fa)
        b, fb = c, fc
        live = (np.abs(fc) > 1e-12) & (np.abs(b - a) > EPSILON)
        todo, a, fa, b, fb = todo[live], a[live], fa[live], b[live], fb[live]
    return np.clip(result, 0.0, peak)

"""Gamut mapping of scene-linear colours by chroma reduction in OkLCh (CSS Color 4 §13.2), vectorised: lightness
and hue are kept, chroma is lowered until the colour is within JND (ΔE_OK 0.02) of its clip into the RGB cube
[0, peak]³, which is then returned (`jnd=0`: until the colour is inside the cube).

Two changes from CSS, so that an interpolated colour, mapped at every frame, moves continuously and can be keyed:
- the chroma is the crossing nearest below the colour's own: a straight line in Oklab is curved in RGB and can
  leave the cube and come back (near the blue corner), so the distance to the clip can fall below JND again at
  lower chroma; CSS's bisection from 0 may land on either crossing, and switching between them from one frame to
  the next jumps (measured: the blue channel by 0.2 between frames 25.00 and 25.01 on Oklab red → blue → green);
- it is found to EPSILON = 1e-10 by regula falsi (Illinois) instead of bisection to 1e-4, which would make a
  staircase over time.
Elsewhere the result is CSS's to its 1e-4 resolution (tests: within ΔE_OK 1.9e-4 of ColorAide's CSS fit).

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


def gamut_map(rgb, peak: float = 1.0, jnd: float = JND) -> tuple[np.ndarray, np.ndarray]:
    """Colours (n, 3) mapped into [0, peak]³ by CSS Color 4's OkLCh chroma reduction (to within `jnd` of the
    clipped colour; 0: to the gamut's edge); also which were mapped.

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
    result[rest] = _reduce_chroma(lch[rest], peak, jnd)
    out[todo] = result
    return out, todo


def _delta(a_lch: np.ndarray, b_rgb: np.ndarray) -> np.ndarray:
    """ΔE_OK between OkLCh colours and linear RGB colours."""
    return np.linalg.norm(from_polar(a_lch) - linear_to_oklab(b_rgb), axis=-1)


EDGE_STEPS = np.array([1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.05, 0.2, 0.5, 1.0])
"""Fractions of the chroma stepped down from the colour to bracket the crossing nearest below it."""


def _edge_bracket(excess, todo: np.ndarray, c: np.ndarray, fc: np.ndarray):
    """(chroma with negative excess, its excess, chroma with positive excess, its excess) around the crossing
    nearest below each chroma c (c's own excess fc is positive)."""
    trial = c[:, None] * (1.0 - EDGE_STEPS[None, :])
    v = excess(trial.ravel(), np.repeat(todo, len(EDGE_STEPS)))[0].reshape(trial.shape)
    first = np.argmax(v < 0.0, axis=1)           # the last step (chroma 0, a grey inside the cube) is negative
    rows = np.arange(len(c))
    a, fa = trial[rows, first], v[rows, first]
    prev = np.maximum(first - 1, 0)
    b = np.where(first > 0, trial[rows, prev], c)
    fb = np.where(first > 0, v[rows, prev], fc)
    return a, fa, b, fb


def _reduce_chroma(lch: np.ndarray, peak: float, jnd: float) -> np.ndarray:
    """The clipped colour at the chroma where it is `jnd` from the unclipped one (what CSS Color 4's binary search
    converges to) or, for jnd = 0, where the colour enters the cube: the crossing nearest below the colour's
    chroma, by the Illinois variant of regula falsi on every colour at once; already within `jnd` at full chroma:
    the clipped colour."""
    def excess(chroma: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        current = lch[rows].copy()
        current[:, 1] = chroma
        rgb = oklab_to_linear(from_polar(current))
        clipped = _clip(rgb, peak)
        if jnd > 0:
            return _delta(current, clipped) - jnd, clipped
        # signed distance to the cube's nearest face: negative inside, positive outside
        return np.maximum(-rgb, rgb - peak).max(axis=1), clipped

    rows = np.arange(len(lch))
    fb, result = excess(lch[:, 1], rows)
    todo = np.flatnonzero(fb >= 0.0)
    b, fb = lch[todo, 1].copy(), fb[todo]
    a, fa = np.zeros(len(todo)), np.zeros(len(todo))
    if len(todo):
        a, fa, b, fb = _edge_bracket(excess, todo, b, fb)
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

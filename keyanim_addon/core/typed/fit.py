"""Writing an interpolated colour as few cubic Bézier segments per RGB channel as keep it within a ΔE_OK bound
(Euclidean distance in Oklab) of the exact in-between at every subframe.

Each key interval is fitted on its own with `core.common.hermite_fit` (the in-between is smooth inside an
interval but only continuous at the keys, so each key gets a slope arriving and one leaving). The per-channel
RGB tolerance starts at bound / max‖J‖ (J: d Oklab / d RGB along the interval) and is halved until the fit's
ΔE_OK, measured on CHECK_SAMPLES points of every segment, is within the bound.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..common.hermite_fit import fit_hermite, hermite_eval
from .interpolate import ColourPlan
from .spaces import delta_e_ok, oklab_jacobian

DEFAULT_BOUND = 0.002
"""Default ΔE_OK bound: a tenth of a just-noticeable difference (about 0.02)."""
CHECK_SAMPLES = 32
"""Points per fitted segment at which ΔE_OK is measured (besides the fitter's own checks)."""
MAX_HALVINGS = 12


@dataclass
class ColourKeys:
    """Keys for the three RGB channels: shared frames, values (K, 3), slopes arriving and leaving (K, 3) in
    value per frame, the interpolation of the segment leaving each key, and the measured fit."""

    frames: np.ndarray
    values: np.ndarray
    slopes_in: np.ndarray
    slopes_out: np.ndarray
    interpolation: list[str]
    max_delta_e: float
    mapped: int
    samples: int

    def evaluate(self, t) -> np.ndarray:
        """The keys' colour (n, 3) at frames t, as Blender evaluates them (CONSTANT and BEZIER segments)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        i = np.clip(np.searchsorted(self.frames, t, side="right") - 1, 0, len(self.frames) - 2)
        out = np.empty((len(t), 3))
        const = np.array([self.interpolation[k] == "CONSTANT" for k in i], dtype=bool)
        out[const] = self.values[i[const]]
        out[t >= self.frames[-1]] = self.values[-1]
        bez = ~const & (t < self.frames[-1])
        for k in np.unique(i[bez]):
            sel = bez & (i == k)
            tk = self.frames[k:k + 2]
            sk = np.stack([self.slopes_out[k], self.slopes_in[k + 1]])
            out[sel] = hermite_eval(t[sel], tk, self.values[k:k + 2], sk)
        return out


def _stepped_keys(plan: ColourPlan) -> ColourKeys:
    """HOLD: the keys as CONSTANT keys; JUMP: a CONSTANT key at each jump as well (exact in every space)."""
    f, c = plan.frames, plan.colours
    if plan.timing == "HOLD":
        frames, values = f, c
    else:
        jump = float(plan.timing_options.get("jump_at", 0.5))
        at = f[:-1] + jump * np.diff(f)
        frames = np.concatenate([f, at])
        values = np.concatenate([c, c[1:]])
        order = np.argsort(frames, kind="stable")
        frames, values = frames[order], values[order]
        keep = np.concatenate([np.diff(frames) > 0, [True]])
        frames, values = frames[keep], values[keep]
    zero = np.zeros_like(values)
    return ColourKeys(frames, values, zero, zero.copy(), ["CONSTANT"] * len(frames), 0.0, 0, 0)


def _measure(plan: ColourPlan, k: int, tk: np.ndarray, vk: np.ndarray, sk: np.ndarray) -> float:
    """Largest ΔE_OK of one interval's fit against the exact in-between, on CHECK_SAMPLES points per segment."""
    u = np.linspace(0.0, 1.0, CHECK_SAMPLES + 1)
    t = (tk[:-1, None] + np.diff(tk)[:, None] * u[None, :]).ravel()
    return float(delta_e_ok(hermite_eval(t, tk, vk, sk), plan.exact(t, k)[0]).max())


def _fit_interval(plan: ColourPlan, k: int, bound: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Knots, values, slopes and measured ΔE_OK of one key interval's fit within `bound`."""
    f0, f1 = plan.frames[k], plan.frames[k + 1]
    f = plan.function(k)
    probe = np.linspace(f0, f1, 65)
    gain = np.linalg.norm(oklab_jacobian(f(probe)), ord=2, axis=(1, 2)).max()
    tol = bound / max(gain, 1e-12)
    best = None
    for _ in range(MAX_HALVINGS):
        tk, vk, sk = fit_hermite(f, f0, f1, tol, max_knots=4000)
        err = _measure(plan, k, tk, vk, sk)
        if best is None or err < best[3]:
            best = (tk, vk, sk, err)
        if err <= bound:
            return tk, vk, sk, err
        tol *= 0.5
    return best


def fit_colour(plan: ColourPlan, bound: float = DEFAULT_BOUND) -> ColourKeys:
    """Bézier (or, for HOLD and JUMP, CONSTANT) keys within `bound` ΔE_OK of the plan's exact in-between;
    ValueError if the bound is not positive and finite. max_delta_e is the measured error (it exceeds the bound
    only if MAX_HALVINGS halvings of the RGB tolerance did not reach it)."""
    if not (np.isfinite(bound) and bound > 0):
        raise ValueError(f"the ΔE_OK bound must be positive and finite, got {bound}")
    if plan.stepped:
        return _stepped_keys(plan)
    frames, values, s_in, s_out, worst = [], [], [], [], 0.0
    for k in range(len(plan.frames) - 1):
        tk, vk, sk, err = _fit_interval(plan, k, bound)
        worst = max(worst, err)
        if k == 0:
            frames.append(tk[:1]), values.append(vk[:1]), s_in.append(sk[:1]), s_out.append(sk[:1])
        else:
            s_out[-1] = np.concatenate([s_out[-1][:-1], sk[:1]])
        frames.append(tk[1:]), values.append(vk[1:]), s_in.append(sk[1:]), s_out.append(sk[1:])
    frames = np.concatenate(frames)
    t = np.linspace(plan.frames[0], plan.frames[-1], 8 * len(frames) + 1)
    mapped = int(plan.exact(t)[1].sum())
    return ColourKeys(frames, np.concatenate(values), np.concatenate(s_in), np.concatenate(s_out),
                      ["BEZIER"] * len(frames), worst, mapped, len(t))

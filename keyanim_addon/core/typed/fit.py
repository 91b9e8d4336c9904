"""Writing interpolated colours as few cubic Bézier segments per RGB channel as keep them within a ΔE_OK bound
(Euclidean distance in Oklab) of the exact in-between at every subframe.

The in-between is smooth inside a key interval but only continuous at the keys, so every key interval is fitted
on its own (each key gets a slope arriving and one leaving), on the normalised time u = T in [0, 1]:
1. every interval at once as UNIFORM_PIECES = 1, 2, 3, 4, 6 or 8 equal cubic pieces (exact values at the knots,
   numeric slopes): the fewest pieces whose ΔE_OK, measured on CHECK_SAMPLES points per piece, is within the
   bound are kept (Oklab with linear timing is a cubic in RGB: always one piece);
2. the rest one by one with `core.common.hermite_fit` (free knots: where the in-between bends, e.g. where gamut
   mapping sets in); the RGB tolerance starts at bound / max‖J‖_F (J = d Oklab / d RGB along the interval) and is
   halved while the measured ΔE_OK is over the bound. Grouping intervals (GROUP > 1: shared knots) is faster
   but needs more keys.
Colours from many F-curve triples (a whole action) are fitted together, one batch per interpolation setting.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..common.hermite_fit import fit_hermite, hermite_eval
from .interpolate import ColourPlan, fix_hues
from .spaces import hue_powerless
from .spaces import linear_to_oklab, oklab_jacobian

DEFAULT_BOUND = 0.002
"""Default ΔE_OK bound: a tenth of a just-noticeable difference (about 0.02)."""
CHECK_SAMPLES = 32
"""Points per fitted segment at which ΔE_OK is measured (besides the fitter's own checks)."""
CHECK_MARGIN = 0.9
"""Fits are accepted at CHECK_MARGIN · bound on the samples, so that the error between samples stays within it
(measured at 100 subframes per frame: 0.00202 for a bound of 0.002 on LCh with no margin)."""
GROUP = 1
"""Key intervals fitted together by hermite_fit with shared knots (sorted by their uniform fit's error)."""
UNIFORM_PIECES = (1, 2, 3, 4, 6, 8)
MAX_HALVINGS = 12
MIN_GAP = 0.02
"""Least frames between two written keys: Blender merges keys closer than 0.01 frames when an F-curve is updated
(measured on 4.3 to 5.2), so closer knots are dropped and the error is measured without them. Where the
in-between changes faster than such keys can follow (OkLCh or LCh through colours outside the spectral locus,
where Oklab's cube root has an infinite slope), the bound may then not be reached: max_delta_e says so."""
_STEP = 1e-4          # the one-sided difference step of the single-cubic slopes, in u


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
        const = np.array([self.interpolation[k] == "CONSTANT" for k in i], dtype=bool)
        f0, f1 = self.frames[i], self.frames[i + 1]
        h = (f1 - f0)[:, None]
        u = ((t - f0) / (f1 - f0))[:, None]
        u2, u3 = u * u, u * u * u
        out = ((2 * u3 - 3 * u2 + 1) * self.values[i] + (u3 - 2 * u2 + u) * h * self.slopes_out[i]
               + (-2 * u3 + 3 * u2) * self.values[i + 1] + (u3 - u2) * h * self.slopes_in[i + 1])
        out[const] = self.values[i[const]]
        out[t >= self.frames[-1]] = self.values[-1]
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


def _channels(plan: ColourPlan, intervals: np.ndarray):
    """g(u) → (n, 3·len(intervals)): the exact in-betweens of the intervals side by side at normalised times u."""
    def g(u: np.ndarray) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=np.float64))
        rgb = plan.exact_at(np.tile(intervals, len(u)), np.repeat(u, len(intervals)))[0]
        return rgb.reshape(len(u), 3 * len(intervals))
    return g


def _errors(g, tk: np.ndarray, vk: np.ndarray, sk: np.ndarray, count: int) -> np.ndarray:
    """Largest ΔE_OK per interval of a shared-knot fit (values, slopes (K, 3·count)), CHECK_SAMPLES per segment."""
    u = (tk[:-1, None] + np.diff(tk)[:, None] * np.linspace(0.0, 1.0, CHECK_SAMPLES + 1)[None, :]).ravel()
    fitted = hermite_eval(u, tk, vk, sk).reshape(len(u), count, 3)
    exact = g(u).reshape(len(u), count, 3)
    return np.linalg.norm(linear_to_oklab(fitted) - linear_to_oklab(exact), axis=-1).max(axis=0)


def _uniform(g, pieces: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`pieces` equal cubics per interval: knots in u, values there and second-order numeric slopes in u
    (central inside, one-sided at 0 and 1)."""
    d = _STEP
    tk = np.linspace(0.0, 1.0, pieces + 1)
    y = g(np.concatenate([tk, [d, 2 * d, 1.0 - 2 * d, 1.0 - d], tk[1:-1] - d, tk[1:-1] + d]))
    k = pieces + 1
    values = y[:k]
    slopes = np.empty_like(values)
    slopes[0] = (-3 * y[0] + 4 * y[k] - y[k + 1]) / (2 * d)
    slopes[-1] = (3 * y[pieces] - 4 * y[k + 3] + y[k + 2]) / (2 * d)
    inner = pieces - 1
    slopes[1:-1] = (y[k + 4 + inner:k + 4 + 2 * inner] - y[k + 4:k + 4 + inner]) / (2 * d)
    return tk, values, slopes


def _hexcone_kinks(plan: ColourPlan, intervals: np.ndarray) -> np.ndarray:
    """Normalised times u in (0, 1) where the hue of an HSV or HSL mix crosses a multiple of 60°: there the
    hexcone's RGB has a kink, which a knot placed exactly keeps from needing a cluster of keys (none otherwise).
    α(u) is inverted by bisection (kinegraphs are monotone)."""
    if plan.space not in ("HSV", "HSL"):
        return np.zeros(0)
    u = np.linspace(0.0, 1.0, 257)
    found = []
    for i in intervals:
        if hue_powerless(plan.coords[i], plan.space) or hue_powerless(plan.coords[i + 1], plan.space):
            continue
        # the unwrapped hue along the interval, as mix() moves it
        lo, hi = fix_hues(plan.coords[i, 0], plan.coords[i + 1, 0], plan.hue)
        if lo == hi:
            continue
        w = plan.alpha(u, plan.frames[i + 1] - plan.frames[i])
        hue = lo + (hi - lo) * w
        for k in np.arange(np.ceil(min(lo, hi) / 60.0), np.floor(max(lo, hi) / 60.0) + 1):
            target = 60.0 * k
            side = np.sign(hue - target)
            cross = np.flatnonzero(side[:-1] * side[1:] <= 0)
            for j in cross[:1]:
                a, b = u[j], u[j + 1]
                for _ in range(50):
                    m = 0.5 * (a + b)
                    wm = plan.alpha(np.array([m]), plan.frames[i + 1] - plan.frames[i])[0]
                    if np.sign(lo + (hi - lo) * wm - target) == side[j]:
                        a = m
                    else:
                        b = m
                found.append(0.5 * (a + b))
    found = np.asarray(found)
    return found[(found > 1e-9) & (found < 1 - 1e-9)]


def _spaced(tk: np.ndarray, gap: float) -> np.ndarray:
    """Which knots (sorted, 0 and 1 included) to keep so that no two are closer than `gap`: from the start, each
    knot closer than `gap` to the last kept one is dropped, and interior knots within `gap` of the end."""
    keep = np.zeros(len(tk), dtype=bool)
    keep[0] = keep[-1] = True
    last = tk[0]
    for i in range(1, len(tk) - 1):
        if tk[i] - last >= gap and tk[-1] - tk[i] >= gap:
            keep[i], last = True, tk[i]
    return keep


def _fit_intervals(plan: ColourPlan, intervals: np.ndarray, bound: float, group: int) -> list:
    """Per interval: knots in u, values (K, 3), slopes in u (K, 3) and the measured ΔE_OK."""
    n = len(intervals)
    out: list = [None] * n
    span = plan.frames[intervals + 1] - plan.frames[intervals]
    probe = np.linspace(0.0, 1.0, 17)
    colours = _channels(plan, intervals)(probe).reshape(len(probe), n, 3)
    # Frobenius norm: an upper bound of the spectral one, without an SVD per sample
    gain = np.sqrt((oklab_jacobian(colours) ** 2).sum(axis=(-2, -1))).max(axis=0)
    tol = bound / np.maximum(gain, 1e-12)
    rest = np.arange(n)
    err = np.full(n, np.inf)
    for pieces in UNIFORM_PIECES:
        if not len(rest):
            break
        g = _channels(plan, intervals[rest])
        tk, vk, sk = _uniform(g, pieces)
        e = _errors(g, tk, vk, sk, len(rest))
        for k in np.flatnonzero(e <= CHECK_MARGIN * bound):
            out[rest[k]] = (tk, vk[:, 3 * k:3 * k + 3], sk[:, 3 * k:3 * k + 3], float(e[k]))
        err[rest] = e
        rest = rest[e > CHECK_MARGIN * bound]
    rest = rest[np.argsort(err[rest], kind="stable")]
    for start in range(0, len(rest), group):
        members = rest[start:start + group]
        best: dict[int, tuple] = {}
        for _ in range(MAX_HALVINGS):
            g = _channels(plan, intervals[members])
            tk, vk, sk = fit_hermite(g, 0.0, 1.0, np.repeat(tol[members], 3), max_knots=4000,
                                     knots=_hexcone_kinks(plan, intervals[members]))
            keep = _spaced(tk, MIN_GAP / float(np.min(span[members])))
            tk, vk, sk = tk[keep], vk[keep], sk[keep]
            e = _errors(g, tk, vk, sk, len(members))
            better = np.ones(len(members), dtype=bool)
            for k, j in enumerate(members):
                piece = (tk, vk[:, 3 * k:3 * k + 3], sk[:, 3 * k:3 * k + 3], float(e[k]))
                if j in best:
                    better[k] = e[k] < 0.9 * best[j][3]
                if j not in best or e[k] < best[j][3]:
                    best[j] = piece
            # done: within the bound, or no longer helped by a finer fit (the knots it adds are too close)
            members = members[(e > CHECK_MARGIN * bound) & better]
            if not len(members):
                break
            tol[members] *= 0.5
        for j, piece in best.items():
            out[j] = piece
    return out


def _batch_key(plan: ColourPlan) -> tuple:
    return plan.space, plan.hue, plan.timing, repr(sorted(plan.timing_options.items())), plan.peak


def _merged(plans: list[ColourPlan]) -> tuple[ColourPlan, list[np.ndarray]]:
    """One plan holding the keys of all (frames shifted to follow each other), and each plan's interval indices
    in it (the intervals joining two plans are never used)."""
    frames, colours, index, shift, start = [], [], [], 0.0, 0
    for p in plans:
        frames.append(p.frames - p.frames[0] + shift)
        colours.append(p.colours)
        index.append(np.arange(start, start + len(p.frames) - 1))
        shift = frames[-1][-1] + 1.0
        start += len(p.frames)
    first = plans[0]
    merged = ColourPlan(np.concatenate(frames), np.concatenate(colours), first.space, first.hue, first.timing,
                        dict(first.timing_options), first.peak)
    return merged, index


def _assemble(plan: ColourPlan, pieces: list) -> ColourKeys:
    """The keys of one plan from its intervals' pieces (knots in u → frames, slopes in u → per frame)."""
    frames, values, s_in, s_out, worst = [], [], [], [], 0.0
    for k, (tk, vk, sk, err) in enumerate(pieces):
        f0, h = plan.frames[k], plan.frames[k + 1] - plan.frames[k]
        fk, sk = f0 + h * tk, sk / h
        fk[-1] = plan.frames[k + 1]
        worst = max(worst, err)
        if k == 0:
            frames.append(fk[:1]), values.append(vk[:1]), s_in.append(sk[:1]), s_out.append(sk[:1])
        else:
            s_out[-1] = np.concatenate([s_out[-1][:-1], sk[:1]])
        frames.append(fk[1:]), values.append(vk[1:]), s_in.append(sk[1:]), s_out.append(sk[1:])
    frames = np.concatenate(frames)
    t = np.linspace(plan.frames[0], plan.frames[-1], 8 * len(frames) + 1)
    mapped = int(plan.exact(t)[1].sum())
    return ColourKeys(frames, np.concatenate(values), np.concatenate(s_in), np.concatenate(s_out),
                      ["BEZIER"] * len(frames), worst, mapped, len(t))


def _check_bound(bound: float) -> None:
    if not (np.isfinite(bound) and bound > 0):
        raise ValueError(f"the ΔE_OK bound must be positive and finite, got {bound}")


def fit_colours(plans: Sequence[ColourPlan], bound: float = DEFAULT_BOUND, group: int = GROUP) -> list[ColourKeys]:
    """Keys for many keyed colours at once (one batch per interpolation setting); see fit_colour."""
    _check_bound(bound)
    out: list = [None] * len(plans)
    batches: dict[tuple, list[int]] = {}
    for j, p in enumerate(plans):
        if p.stepped:
            out[j] = _stepped_keys(p)
        else:
            batches.setdefault(_batch_key(p), []).append(j)
    for members in batches.values():
        merged, index = _merged([plans[j] for j in members])
        pieces = _fit_intervals(merged, np.concatenate(index), bound, group)
        at = 0
        for j, idx in zip(members, index):
            out[j] = _assemble(plans[j], pieces[at:at + len(idx)])
            at += len(idx)
    return out


def fit_colour(plan: ColourPlan, bound: float = DEFAULT_BOUND) -> ColourKeys:
    """Bézier (or, for HOLD and JUMP, CONSTANT) keys within `bound` ΔE_OK of the plan's exact in-between;
    ValueError if the bound is not positive and finite. max_delta_e is the measured error (over the bound only
    if MAX_HALVINGS halvings of the RGB tolerance did not reach it)."""
    return fit_colours([plan], bound)[0]

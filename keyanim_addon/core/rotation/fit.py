"""Fit rotation channels on every key interval at once with evenly spaced knots (vectorised over intervals).

The interval-by-interval adaptive fit (rotation_bezier._fit_interval) calls the interpolation hundreds of
times on small arrays; here each pass evaluates all intervals in one call. Per interval the number of
even pieces grows from one (by the error ratio, Hermite error ∝ h⁴) until the orientation error
holds, then is bisected down to the fewest that pass; this search samples 10 points per frame. The
result is then checked as the adaptive fit checks it: the float64 angle between the Hermite channels
(as Blender builds the orientation from them) and the exact orientation at 40 fixed points per frame
(at least 40 per interval, at least 20 per piece, so pieces stay ≥ 0.5 frame long here); intervals
that fail get one more piece until they pass.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

SAMPLES_PER_FRAME = 40
MIN_SAMPLES = 40
SEARCH_PER_FRAME = 10
SEARCH_MIN_SAMPLES = 16
MIN_PIECE_SAMPLES = 20
"""Fewest error samples per piece: intervals that need shorter pieces are left to the adaptive fit."""
STEP = 0.01
"""Finite-difference step (frames) of the knot slopes, as rotation_bezier._slopes."""

ChannelFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(times (n,), interval index (n,)) -> channels (n, m), continuous inside each interval."""
QuatFn = Callable[[np.ndarray], np.ndarray]

_CENTRAL = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0
_FORWARD = np.array([-25.0, 48.0, -36.0, 16.0, -3.0]) / 12.0


@dataclass
class UniformFit:
    """Per interval: pieces (0: none within the cap), max orientation error, and the knots of the fit."""

    pieces: np.ndarray
    errors: np.ndarray
    knots: list[np.ndarray]
    values: list[np.ndarray]
    slopes: list[np.ndarray]


def _to_quat(ch: np.ndarray, rotation_mode: str, from_mode: Callable) -> np.ndarray:
    """Unit quaternions of channels (the quaternion case without the checks of from_mode)."""
    if rotation_mode == "QUATERNION":
        return ch / np.sqrt(np.einsum("ij,ij->i", ch, ch))[:, None]
    return from_mode(ch, rotation_mode)


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angles between unit quaternions (sign ignored), 4·atan2(|a-b|, |a+b|)."""
    b = np.where((np.einsum("ij,ij->i", a, b) < 0.0)[:, None], -b, b)
    d, s = a - b, a + b
    return 4.0 * np.arctan2(np.sqrt(np.einsum("ij,ij->i", d, d)), np.sqrt(np.einsum("ij,ij->i", s, s)))


class Batch:
    """Fixed error samples and exact orientations of the key intervals, and one fit pass over any subset."""

    def __init__(self, quat_fn: QuatFn, rotation_mode: str, k: np.ndarray, from_mode: Callable,
                 per_frame: int = SAMPLES_PER_FRAME, least: int = MIN_SAMPLES):
        self.channels: ChannelFn = lambda t, seg: None
        self.mode, self.from_mode = rotation_mode, from_mode
        self.a, self.b = k[:-1], k[1:]
        self.length = np.diff(k)
        self.h = np.minimum(STEP, self.length / 16.0)
        ns = np.maximum(least, np.ceil(per_frame * self.length).astype(int))
        self.ns = ns + 1                                        # both ends of every interval
        self.s_start = np.concatenate([[0], np.cumsum(self.ns)[:-1]])
        seg, j = self._ragged(self.ns)
        u = j / ns[seg]
        self.s_u, self.s_seg = u, seg
        ts = np.where(j == ns[seg], self.b[seg], self.a[seg] + self.length[seg] * u)
        self.exact = np.asarray(quat_fn(ts), dtype=np.float64)
        self.exact = self.exact / np.sqrt(np.einsum("ij,ij->i", self.exact, self.exact))[:, None]

    @staticmethod
    def _ragged(counts: np.ndarray, which: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Interval index and position inside it of every element of runs of ``counts`` (for ``which``)."""
        which = np.arange(len(counts)) if which is None else which
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        seg = np.repeat(which, counts)
        j = np.arange(int(np.sum(counts))) - np.repeat(starts, counts)
        return seg, j

    def knots(self, idx: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Knot times, interval index, values and slopes of ``n`` even pieces on intervals ``idx``."""
        seg, j = self._ragged(n + 1, idx)
        nn = np.repeat(n, n + 1)
        t = np.where(j == nn, self.b[seg], self.a[seg] + self.length[seg] * (j / nn))
        h = self.h[seg]
        lo, hi = t - 2 * h < self.a[seg], t + 2 * h > self.b[seg]
        steps = np.arange(5, dtype=np.float64)
        off = np.where(lo[:, None], steps, np.where(hi[:, None], -steps, steps - 2.0)) * h[:, None]
        y = np.asarray(self.channels((t[:, None] + off).ravel(), np.repeat(seg, 5)), dtype=np.float64)
        y = y.reshape(len(t), 5, -1)
        w = np.where(lo[:, None], _FORWARD, np.where(hi[:, None], -_FORWARD, _CENTRAL)) / h[:, None]
        slopes = np.einsum("nj,njm->nm", w, y)
        values = y[np.arange(len(t)), np.where(lo | hi, 0, 2)]
        return t, seg, values, slopes

    def errors(self, idx: np.ndarray, n: np.ndarray, values: np.ndarray, slopes: np.ndarray) -> np.ndarray:
        """Max orientation error (rad) per interval (``idx`` ascending) of the Hermite through ``knots``' knots.

        The pieces are evaluated as cubics in the local parameter w (Horner), one gather per sample.
        """
        if len(idx) == len(self.length):
            sample, local = slice(None), self.s_seg
        else:
            sample = np.flatnonzero(np.isin(self.s_seg, idx))
            local = np.searchsorted(idx, self.s_seg[sample])
        u = self.s_u[sample]
        nn = n[local]
        p = np.minimum((u * nn).astype(int), nn - 1)
        base = np.concatenate([[0], np.cumsum(n + 1)[:-1]])[local] + p
        w = (u * nn - p)[:, None]
        h = np.repeat(self.length[idx] / n, n + 1)[:-1, None]
        v0, v1, d0, d1 = values[:-1], values[1:], h * slopes[:-1], h * slopes[1:]
        coef = np.stack([v0, d0, 3.0 * (v1 - v0) - 2.0 * d0 - d1, 2.0 * (v0 - v1) + d0 + d1], axis=1)[base]
        ch = ((coef[:, 3] * w + coef[:, 2]) * w + coef[:, 1]) * w + coef[:, 0]
        ang = _angles(_to_quat(ch, self.mode, self.from_mode), self.exact[sample])
        return np.maximum.reduceat(ang, np.concatenate([[0], np.cumsum(self.ns[idx])[:-1]]))


def batches(quat_fn: QuatFn, rotation_mode: str, key_times: np.ndarray, from_mode: Callable) -> tuple["Batch", "Batch"]:
    """The search and the check sample grids of the key intervals, with their exact orientations."""
    k = np.asarray(key_times, dtype=np.float64)
    return (Batch(quat_fn, rotation_mode, k, from_mode, SEARCH_PER_FRAME, SEARCH_MIN_SAMPLES),
            Batch(quat_fn, rotation_mode, k, from_mode))


def fit_uniform(channels: ChannelFn, grids: tuple["Batch", "Batch"], limit: float, cap: np.ndarray,
                only: np.ndarray | None = None) -> UniformFit:
    """Fewest even pieces per interval (at most ``cap``) whose orientation error stays within ``limit`` rad.

    ``grids`` (from ``batches``) hold the intervals and exact orientations, reusable for other channel
    functions; ``only`` restricts the work to some intervals (the others get 0 pieces).
    """
    batch, check = grids
    K = len(batch.length)
    batch.channels = check.channels = channels
    todo = np.arange(K) if only is None else np.asarray(only, dtype=int)
    cap = np.maximum(1, np.minimum(np.asarray(cap, dtype=int), (check.ns - 1) // MIN_PIECE_SAMPLES))
    best = np.zeros(K, dtype=int)
    best_err = np.full(K, math.inf)
    lo = np.ones(K, dtype=int)
    n = np.ones(K, dtype=int)

    def run(idx: np.ndarray) -> np.ndarray:
        _, _, v, s = batch.knots(idx, n[idx])
        return batch.errors(idx, n[idx], v, s)

    active = todo
    while len(active):                                          # grow until the bound holds
        err = run(active)
        ok = err <= limit
        best[active[ok]], best_err[active[ok]] = n[active[ok]], err[ok]
        bad = active[~ok]
        lo[bad] = n[bad] + 1
        grow = np.ceil(n[bad] * (err[~ok] / limit) ** 0.25 * 1.1).astype(int)
        stuck = n[bad] >= cap[bad]
        n[bad] = np.minimum(np.maximum(n[bad] + 1, grow), cap[bad])
        active = bad[~stuck]
    active = todo[(best[todo] > 0) & (lo[todo] < best[todo])]
    while len(active):                                          # bisect down to the fewest that pass
        n[active] = (lo[active] + best[active]) // 2
        err = run(active)
        ok = err <= limit
        best[active[ok]], best_err[active[ok]] = n[active[ok]], err[ok]
        lo[active[~ok]] = n[active[~ok]] + 1
        active = active[lo[active] < best[active]]
    active = todo[best[todo] > 0]
    while len(active):                                          # the check at 40 points per frame
        _, _, v, s = check.knots(active, best[active])
        err = check.errors(active, best[active], v, s)
        best_err[active] = err
        bad = active[err > limit]
        best[bad[best[bad] >= cap[bad]]] = 0
        bad = bad[best[bad] > 0]
        best[bad] += 1
        active = bad
    done = todo[best[todo] > 0]
    knots, values, slopes = [None] * K, [None] * K, [None] * K
    if len(done):
        t, seg, v, s = batch.knots(done, best[done])
        cuts = np.cumsum(best[done] + 1)[:-1]
        for i, tk, vk, sk in zip(done, np.split(t, cuts), np.split(v, cuts), np.split(s, cuts)):
            knots[i], values[i], slopes[i] = tk, vk, sk
    return UniformFit(best, best_err, knots, values, slopes)

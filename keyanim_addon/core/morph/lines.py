"""Beier-Neely feature-based warping (SIGGRAPH 1992), vectorised in float32 numpy.

Lines are (N, 4) arrays of [x0, y0, x1, y1] in pixel coordinates (origin top-left, y down).
For a destination pixel X and a destination line PQ:
    u = (X - P)·(Q - P) / |Q - P|²,  v = (X - P)·perp(Q - P) / |Q - P|,  perp(x, y) = (-y, x)
and the source line P'Q' maps it to X' = P' + u (Q' - P') + v perp(Q' - P') / |Q' - P'|.
dist is |v| for 0 <= u <= 1 and the distance to the nearer endpoint beyond the segment; each
line weighs (|Q - P|^p / (a + dist))^b and X reads the image at the weighted mean of the X'.
"""
from __future__ import annotations

import threading
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from .adaptive import SPACING, AdaptiveField, check_tolerance
from .sample import FRAME_ARRAYS, Scratch, bilinear, check_border, check_out, for_blocks, worker_pool

CHUNK_PIXELS = 24576
"""Pixels per block of rows: a (lines, pixels) float32 array of 20 lines is 1.9 MiB. Same-run
medians of a morph frame: 16384 px 36.5 / 337 ms (512² 10 lines / 1080p 20 lines), 24576 px
29.9 / 320 ms, 32768 px 34.0 / 309 ms."""

ADAPTIVE_CHUNK_PIXELS = 65536
"""Pixels per block with the adaptive field, whose blocks mostly interpolate and look up: fewer,
longer numpy calls lose less to the interpreter lock. Same-run medians of a 1080p 20-line frame,
two threads: 24576 px 253-296 ms, 61440 px 199-201 ms, 92160 px 197-219 ms; 512², 10 lines:
32-34 ms against 29-30 ms (65536 px). The exact field gains nothing from larger blocks (its
(lines, pixels) arrays leave the cache: 333 against 335-352 ms)."""

SUM_TILE = 6144
"""Pixels per np.einsum of the weighted sums: the (lines, tile) weights and (sums, tile) results
stay in the core's cache (the whole-block product was 1.2x slower at 20 lines)."""

ROW_PAD = 16
"""Floats between the field's two per-line work arrays (see FieldPlan._buffers)."""

POINT_CHUNK = 24576
"""Points per pass of FieldPlan.points (the scattered pixels an adaptive field computes exactly)."""

MIN_LINE_LENGTH = 1e-3
"""Lines shorter than this (pixels) are rejected as zero-length."""


@dataclass(frozen=True)
class FieldParams:
    """The Beier-Neely weight parameters: weight = (length^p / (a + dist))^b."""

    a: float = 1.0
    b: float = 2.0
    p: float = 0.5

    def __post_init__(self) -> None:
        """Reject parameters that make the weights meaningless."""
        if not (np.isfinite(self.a) and self.a > 0):
            raise ValueError(f"a must be > 0 (it keeps the weight finite on a line), got {self.a}")
        if not (np.isfinite(self.b) and 0 <= self.b <= 8):
            raise ValueError(f"b must be in [0, 8], got {self.b}")
        if not (np.isfinite(self.p) and 0 <= self.p <= 1):
            raise ValueError(f"p must be in [0, 1], got {self.p}")


def check_lines(lines: np.ndarray, name: str = "lines") -> np.ndarray:
    """Validate an (N, 4) array of non-degenerate line segments; return it as float64."""
    arr = np.asarray(lines, np.float64)
    if arr.ndim != 2 or arr.shape[1] != 4 or arr.shape[0] < 1:
        raise ValueError(f"{name} must be a list of [x0, y0, x1, y1], got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contain NaN or infinite coordinates")
    length = np.hypot(arr[:, 2] - arr[:, 0], arr[:, 3] - arr[:, 1])
    short = np.flatnonzero(length < MIN_LINE_LENGTH)
    if short.size:
        raise ValueError(f"{name}: line {int(short[0])} has zero length")
    return arr


def check_line_pair(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate corresponding source and target lines (same count, none zero-length)."""
    src = check_lines(source, "source lines")
    dst = check_lines(target, "target lines")
    if src.shape != dst.shape:
        raise ValueError(f"source has {len(src)} lines but target has {len(dst)}: they must pair up")
    return src, dst


def _affine_terms(dst: np.ndarray, src: np.ndarray) -> np.ndarray:
    """Per line, u, v and the displacement X' - X as affine functions of (x, y): (N, 4, 3)."""
    p, q = dst[:, :2], dst[:, 2:]
    d = q - p
    length = np.hypot(d[:, 0], d[:, 1])
    perp = np.stack([-d[:, 1], d[:, 0]], 1)
    u = np.column_stack([d / length[:, None] ** 2, -(p * d).sum(1) / length ** 2])
    v = np.column_stack([perp / length[:, None], -(p * perp).sum(1) / length])
    ps, qs = src[:, :2], src[:, 2:]
    ds = qs - ps
    ls = np.hypot(ds[:, 0], ds[:, 1])
    perps = np.stack([-ds[:, 1], ds[:, 0]], 1) / ls[:, None]
    # X' = ps + u ds + v perps, with u and v affine in (x, y)
    xp = ds[:, 0:1] * u + perps[:, 0:1] * v
    yp = ds[:, 1:2] * u + perps[:, 1:2] * v
    xp[:, 2] += ps[:, 0]
    yp[:, 2] += ps[:, 1]
    # store the displacement X' - X: exact zeros for an identity pair, so no round-off
    xp[:, 0] -= 1.0
    yp[:, 1] -= 1.0
    return np.stack([u, v, xp, yp], 1)


class FieldPlan:
    """What a warp's field needs that depends only on the lines: built once per warp, not per block.

    The weights depend only on the destination lines, so several warps toward the same
    in-between shape (source and target image of a morph) share them. Per line, the signed
    distance along the line from its middle (u·L - L/2) and v, and the weighted sums of the
    per-line displacements, are matrix products (BLAS); the weights are float32 element-wise
    passes over a (lines, pixels) block, in work arrays reused from block to block.
    """

    def __init__(self, dest_lines: np.ndarray, source_line_sets: list, params: FieldParams) -> None:
        """Precompute the per-line affine terms and the weight constants."""
        dl = dest_lines
        length = np.hypot(dl[:, 2] - dl[:, 0], dl[:, 3] - dl[:, 1])
        terms = [_affine_terms(dl, s) for s in source_line_sets]
        along = terms[0][:, 0] * length[:, None]
        along[:, 2] -= length / 2
        self.uv = np.concatenate([along, terms[0][:, 1]], 0)          # (2n, 3) float64
        self.uv32 = self.uv.astype(np.float32)
        disp = np.concatenate([np.concatenate([t[:, 2], t[:, 3]], 1) for t in terms], 1)
        self.disp_t = np.ascontiguousarray(disp.T.astype(np.float32))  # (6k, n)
        self.half = (length / 2).astype(np.float32)[:, None, None]
        self.lp = (length ** params.p).astype(np.float32)[:, None, None]
        self.params = params
        self.dest_lines = dl
        self.n = dl.shape[0]
        self.count = len(terms)
        self._local = threading.local()

    def _buffers(self, r: int, w: int) -> tuple:
        """This thread's float32 work arrays, reused block after block (fresh large temporaries
        cost page faults): distance along and across each line, (n, r, w) each, and the (6k, r * w)
        weighted sums; views of the largest ones this thread needed so far.

        The two (n, r, w) arrays start ROW_PAD (or 2 ROW_PAD) floats beyond the end of the first,
        never an exact multiple of 4 KiB apart: there the CPU mistakes the loads of one for the
        stores to the other (4K aliasing), which made t += v 2.8x slower.
        """
        size = self.n * r * w
        store = getattr(self._local, "store", None)
        rows = self.disp_t.shape[0]
        if store is None or store[1].size < rows * r * w:
            store = self._local.store = (np.empty(2 * size + 2 * ROW_PAD, np.float32),
                                         np.empty(rows * r * w, np.float32))
        both, sums = store
        gap = ROW_PAD if (size + ROW_PAD) % 1024 else 2 * ROW_PAD      # 1024 floats = 4 KiB
        return (both[:size].reshape(self.n, r, w),
                both[size + gap:2 * size + gap].reshape(self.n, r, w),
                sums[:rows * r * w].reshape(rows, r * w))

    def coords(self, x: np.ndarray, y: np.ndarray) -> list:
        """Source positions for pixels at x (W,) on rows y (R,), one (sx, sy) per source line set."""
        sums = self.grid(x, y)
        return [(sums[2 * k], sums[2 * k + 1]) for k in range(self.count)]

    def grid(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Source positions for pixels at x (W,) on rows y (R,): (2 * sets, R, W), rows sx, sy."""
        x64 = np.asarray(x, np.float64)
        y64 = np.asarray(y, np.float64)
        pts = np.empty((3, y64.size, x64.size), np.float32)
        pts[0] = x64
        pts[1] = y64[:, None]
        pts[2] = 1
        return self._field(pts.reshape(3, -1), (y64.size, x64.size),
                           x64.astype(np.float32), y64.astype(np.float32)[:, None])

    def points(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Source positions at scattered points (px, py flat): (2 * sets, P), rows sx, sy per set."""
        size = px.size
        out = np.empty((2 * self.count, size), np.float32)
        for p0 in range(0, size, POINT_CHUNK):
            m = min(POINT_CHUNK, size - p0)
            pts = np.empty((3, m), np.float32)
            pts[0] = px[p0:p0 + m]
            pts[1] = py[p0:p0 + m]
            pts[2] = 1
            out[:, p0:p0 + m] = self._field(pts, (1, m), pts[0], pts[1]).reshape(2 * self.count, m)
        return out

    def _field(self, pts: np.ndarray, shape: tuple, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Source positions (2 * sets,) + shape at the points pts (3, P) = (x, y, 1), which are
        the pixels xs, ys broadcast to shape (R, W)."""
        f32 = np.float32
        n = self.n
        t, v, sums = self._buffers(*shape)
        np.einsum("jk,kp->jp", self.uv32[:n], pts, out=t.reshape(n, -1))
        np.einsum("jk,kp->jp", self.uv32[n:], pts, out=v.reshape(n, -1))
        np.abs(t, out=t)
        np.subtract(t, self.half, out=t)
        np.maximum(t, f32(0.0), out=t)
        np.multiply(t, t, out=t)
        np.multiply(v, v, out=v)
        np.add(t, v, out=t)
        np.sqrt(t, out=t)
        np.add(t, f32(self.params.a), out=t)
        np.divide(self.lp, t, out=t)
        b = self.params.b
        if b == 2.0:
            np.multiply(t, t, out=t)
        elif b != 1.0:
            np.power(t, f32(b), out=t)
        flat = t.reshape(n, -1)
        wsum = flat.sum(axis=0).reshape(shape)
        for p0 in range(0, flat.shape[1], SUM_TILE):
            cols = slice(p0, p0 + SUM_TILE)
            np.einsum("jk,kp->jp", self.disp_t, flat[:, cols], out=sums[:, cols])
        sums = sums.reshape((-1,) + shape)
        out = np.empty((2 * self.count,) + shape, f32)
        for k in range(self.count):
            c = sums[6 * k:6 * k + 6]
            for axis, (c0, c1, c2, base) in enumerate(((c[0], c[1], c[2], xs), (c[3], c[4], c[5], ys))):
                d = out[2 * k + axis]
                np.multiply(c0, xs, out=d)
                d += c1 * ys
                d += c2
                d /= wsum
                d += base
        return out


def field_coords(x: np.ndarray, y: np.ndarray, dest_lines: np.ndarray,
                 source_line_sets: list[np.ndarray], params: FieldParams) -> list:
    """Source positions for pixels at x (W,) on rows y (R,), one (sx, sy) per source line set."""
    return FieldPlan(dest_lines, source_line_sets, params).coords(x, y)


def subsample_offsets(supersample: int) -> np.ndarray:
    """Offsets inside a pixel of an s x s grid of subsamples, centred on the pixel centre."""
    if not (isinstance(supersample, (int, np.integer)) and 1 <= supersample <= 8):
        raise ValueError(f"supersample must be an integer from 1 to 8, got {supersample!r}")
    return (np.arange(supersample) + 0.5) / supersample - 0.5


def feature_warp_many(images: list, dest_lines: np.ndarray, source_line_sets: list,
                      params: FieldParams, border: str = "CLAMP",
                      supersample: int = 1, dissolve: Optional[float] = None,
                      tolerance: float = 0.0,
                      finish: Optional[Callable[[np.ndarray], None]] = None,
                      scratch: Optional[Scratch] = None,
                      out: Optional[list] = None) -> list[np.ndarray]:
    """Warp each image (H, W, C) from its source lines to the shared dest_lines.

    tolerance > 0 computes the field adaptively, within that many pixels of the exact field
    (see morph_adaptive); 0 computes it exactly at every pixel. With `dissolve` = τ (two images)
    the two warps are cross-dissolved block by block, S·(1 - τ) + T·τ exactly as
    `morph.cross_dissolve` computes it, and the list holds only the result: the warped images are
    never stored whole (two image writes and reads fewer). `finish` runs on each finished block
    of output rows in place, while it is in cache (the linear-light morph encodes there). `scratch`
    lends the blocks' work arrays (a sequence passes one for all its frames: see sample.Scratch). `out`, a list
    of one array per result (C-contiguous float32 of the images' shape), receives the results instead of new
    arrays (a bake's loop passes the same ones every frame). With one sample and an adaptive field the field's
    node rows are a kept array (sample.FRAME_ARRAYS), so a frame allocates nothing of 8 MiB or more.
    """
    mode = check_border(border)
    offsets = subsample_offsets(supersample)
    tolerance = check_tolerance(tolerance)
    images = [np.asarray(img, np.float32) for img in images]
    h, w, _ = images[0].shape
    fused = dissolve is not None
    if fused and len(images) != 2:
        raise ValueError("a fused dissolve needs exactly two images")
    count = 1 if fused else len(images)
    if out is not None and len(out) != count:
        raise ValueError(f"out must hold {count} arrays, got {len(out)}")
    outs = [check_out(None if out is None else out[k], images[k].shape, *images) for k in range(count)]
    step = block_rows(w, tolerance)
    scale = np.float32(1.0 / offsets.size ** 2)
    plan = FieldPlan(dest_lines, source_line_sets, params)
    fields = {}
    tau = np.float32(dissolve if fused else 0.0)
    keep = np.float32(1.0) - tau
    scratch = scratch or Scratch()
    single = offsets.size == 1

    def block(r0: int) -> None:
        """Warp the rows r0 .. r0 + step of every image, in a store of the scratch."""
        with scratch.lease():
            warp_block(r0)

    def warp_block(r0: int) -> None:
        """Warp the rows r0 .. r0 + step of every image."""
        rows = np.arange(r0, min(h, r0 + step))
        sl = slice(rows[0], rows[-1] + 1)
        if single:      # one subsample writes straight into the output rows (contiguous in C order)
            targets = ([outs[0][sl], scratch.get("other", outs[0][sl].shape)] if fused
                       else [out[sl] for out in outs])
        acc = [None] * len(images)
        for oy in offsets:
            for ox in offsets:
                coords = _pairs(fields[oy, ox].rows(rows[0], rows[-1] + 1))
                for k, (img, (sx, sy)) in enumerate(zip(images, coords)):
                    if single:
                        acc[k] = bilinear(img, sx, sy, mode, targets[k], scratch)
                        continue
                    sample = bilinear(img, sx, sy, mode, scratch=scratch)
                    if acc[k] is None:
                        acc[k] = sample * scale
                    else:
                        acc[k] += sample * scale
        if fused:
            first, second = acc
            first *= keep
            second *= tau
            first += second
            if not single:
                outs[0][sl] = first
        elif not single:
            for out, blk in zip(outs, acc):
                out[sl] = blk
        if finish is not None:
            for out in outs:
                finish(out[sl])

    kept = single and tolerance > 0
    with worker_pool() as pool, (FRAME_ARRAYS.lease("node_rows", AdaptiveField.node_rows_shape(plan, w, h))
                                 if kept else nullcontext()) as node_rows:
        fields = {(oy, ox): band_field(plan, w, h, 0.5 + ox, 0.5 + oy, tolerance, pool, node_rows)
                  for oy in offsets for ox in offsets}
        for_blocks(block, range(0, h, step), pool)
    return outs


class ExactField:
    """The exact field of a FieldPlan on the pixels x0 + i, y0 + j of a width-wide grid, band by
    band of rows: AdaptiveField's interface for tolerance 0."""

    def __init__(self, plan: FieldPlan, width: int, x0: float, y0: float) -> None:
        """Keep the plan and the grid's pixel columns."""
        self.plan, self.xs, self.y0 = plan, np.arange(width) + x0, y0

    def rows(self, j0: int, j1: int) -> np.ndarray:
        """Source positions of the pixel rows j0 .. j1: (2 * sets, j1 - j0, width)."""
        return self.plan.grid(self.xs, np.arange(j0, j1) + self.y0)


def band_field(plan: FieldPlan, width: int, height: int, x0: float, y0: float, tolerance: float,
               pool=None, node_rows: Optional[np.ndarray] = None):
    """The field a warp reads band by band: adaptive for tolerance > 0 (its nodes and exact pixels
    computed now, on `pool`, its node rows in `node_rows` if given), else exact at every pixel."""
    if tolerance > 0:
        return AdaptiveField(plan, width, height, x0, y0, tolerance, pool, node_rows)
    return ExactField(plan, width, x0, y0)


def block_rows(width: int, tolerance: float) -> int:
    """Rows per block of about CHUNK_PIXELS pixels, or ADAPTIVE_CHUNK_PIXELS in a multiple of the
    node spacing with the adaptive field."""
    if tolerance > 0:
        step = max(1, ADAPTIVE_CHUNK_PIXELS // max(width, 1))
        return max(SPACING, step - step % SPACING)
    return max(1, CHUNK_PIXELS // max(width, 1))


def _pairs(planes: np.ndarray) -> list:
    """(2 * sets, ...) planes as one (sx, sy) pair per line set."""
    return [(planes[k], planes[k + 1]) for k in range(0, len(planes), 2)]


def feature_warp(image: np.ndarray, source_lines: np.ndarray, target_lines: np.ndarray,
                 params: FieldParams = FieldParams(), border: str = "CLAMP",
                 supersample: int = 1, tolerance: float = 0.0) -> np.ndarray:
    """Warp image so that its source_lines move onto target_lines (tolerance: see
    feature_warp_many)."""
    src, dst = check_line_pair(source_lines, target_lines)
    return feature_warp_many([image], dst, [src], params, border, supersample,
                             tolerance=tolerance)[0]


def feature_source_coords(width: int, height: int, source_lines: np.ndarray,
                          target_lines: np.ndarray, params: FieldParams,
                          tolerance: float = 0.0) -> tuple:
    """The (sx, sy) source position, each (H, W) float32, read for every target pixel centre
    (tolerance: see feature_warp_many)."""
    src, dst = check_line_pair(source_lines, target_lines)
    return feature_source_coords_many(width, height, [src], dst, params, tolerance)[0]


def feature_source_coords_many(width: int, height: int, source_line_sets: list,
                               dest_lines: np.ndarray, params: FieldParams,
                               tolerance: float = 0.0) -> list:
    """feature_source_coords for several source line sets toward the same dest_lines, one (sx, sy)
    each: the weights, which depend only on dest_lines, are computed once for all."""
    dst = check_lines(dest_lines, "target lines")
    sets = [check_line_pair(src, dst)[0] for src in source_line_sets]
    tolerance = check_tolerance(tolerance)
    maps = np.empty((2 * len(sets), height, width), np.float32)
    step = block_rows(width, tolerance)
    plan = FieldPlan(dst, sets, params)
    with worker_pool() as pool:
        field = band_field(plan, width, height, 0.5, 0.5, tolerance, pool)

        def block(r0: int) -> None:
            """Fill the rows r0 .. r0 + step."""
            r1 = min(height, r0 + step)
            maps[:, r0:r1] = field.rows(r0, r1)

        for_blocks(block, range(0, height, step), pool)
    return _pairs(maps)

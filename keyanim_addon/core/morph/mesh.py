"""Smythe's two-pass mesh warp (ILM 1990), as the course describes it, vectorised in numpy.

Meshes are (rows, cols, 2) arrays of (x, y) control points in pixel coordinates (origin at the
top-left corner, y down). The boundary points lie on the image border and stay fixed; every
column must be monotone in y and every row monotone in x (no folds).

The splines through the mesh lines are monotone cubic Hermite splines (Fritsch-Carlson slopes,
the same as scipy's PchipInterpolator): they never overshoot between control points, so a
monotone mesh gives monotone 1D mappings. Each pass resamples every output pixel with a box
filter over its mapped interval (morph_sample.box_taps): linear interpolation where the mapping
stretches, area averaging where it compresses (antialiasing).
"""
from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from typing import Callable, Optional

import numpy as np

from .sample import (FRAME_ARRAYS, Scratch, box_taps, check_border, check_out, for_blocks, gather_taps, resample_planes,
                     worker_pool)

BORDER_TOLERANCE = 1e-3
"""How far (pixels) a boundary control point may lie from the image border."""

ROW_BLOCK = 64
BLOCK_PIXELS = 65536
"""Output lines resampled at once: ROW_BLOCK, or more on images narrower than BLOCK_PIXELS /
ROW_BLOCK, so that a block has at least BLOCK_PIXELS pixels: a block's ~60 numpy calls hold the
interpreter, which on small images costs more than the bigger blocks' temporaries (same-run
medians at 512²: 8x8 mesh 64 rows 18.6-22.6 ms, 128 rows 16.1-20.5 ms; 16x16 21.1-24.5 and
19.6-23.6 ms). Bounds a pass's temporary memory (about 10 MB per thread at 1080p, where 32- and
128-row blocks measured slower)."""

MAX_TAPS = 8
"""Widest filter done as weighted taps; a block that compresses more than MAX_TAPS - 1 source
pixels into one falls back to prefix-sum area resampling (resample_planes)."""

PAD_LOW, PAD_HIGH = 2, MAX_TAPS + 1
"""Border pixels added before and after each line: the maps stay within the image (its boundary
points are fixed) and a window widens by half a pixel, so taps never read beyond these."""


def pchip_slopes(xk: np.ndarray, yk: np.ndarray) -> np.ndarray:
    """Fritsch-Carlson slopes (B, n) of monotone cubic Hermite splines through knots (B, n)."""
    h = np.diff(xk, axis=1)
    delta = np.diff(yk, axis=1) / h
    n = xk.shape[1]
    m = np.zeros_like(yk)
    if n == 2:
        m[:, 0] = delta[:, 0]
        m[:, 1] = delta[:, 0]
        return m
    w1 = 2 * h[:, 1:] + h[:, :-1]
    w2 = h[:, 1:] + 2 * h[:, :-1]
    d0, d1 = delta[:, :-1], delta[:, 1:]
    same = (np.sign(d0) * np.sign(d1)) > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        inner = (w1 + w2) / (w1 / d0 + w2 / d1)
    m[:, 1:-1] = np.where(same, inner, 0.0)
    m[:, 0] = _edge_slope(h[:, 0], h[:, 1], delta[:, 0], delta[:, 1])
    m[:, -1] = _edge_slope(h[:, -1], h[:, -2], delta[:, -1], delta[:, -2])
    return m


def _edge_slope(h0: np.ndarray, h1: np.ndarray, d0: np.ndarray, d1: np.ndarray) -> np.ndarray:
    """Shape-preserving three-point end slope (Moler, Numerical Computing with MATLAB, 3.6)."""
    d = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
    d = np.where(np.sign(d) != np.sign(d0), 0.0, d)
    flip = (np.sign(d0) != np.sign(d1)) & (np.abs(d) > np.abs(3 * d0))
    return np.where(flip, 3 * d0, d)


def pchip_eval(xk: np.ndarray, yk: np.ndarray, xq: np.ndarray,
               grid: Optional[tuple] = None) -> np.ndarray:
    """Evaluate B monotone cubic Hermite splines (knots (B, n), increasing x) at xq (B, m).

    Outside the knots the spline continues linearly with its end slope. grid=(start, count)
    says that every row of xq is start + arange(count): the pieces are then found by counting
    (a cumulative sum) instead of a search.
    """
    xk = np.asarray(xk, np.float64)
    yk = np.asarray(yk, np.float64)
    xq = np.asarray(xq, np.float64)
    b, n = xk.shape
    m = pchip_slopes(xk, yk)
    # one table of n + 1 pieces per spline, each y = c0 + c1 d + c2 d² + c3 d³ with d = x - base:
    # piece 0 the linear continuation below the first knot, 1 .. n-1 the cubics, n the linear
    # continuation above the last knot; a query's piece is the number of knots <= it
    table = _pieces(xk, yk, m).reshape(5, -1)
    if grid is None:
        lo = xk.min()
        span = xk.max() - lo + 1.0 + np.abs(xq).max() * 2
        offset = (np.arange(b) * span)[:, None]
        keys = (xk - lo + offset).ravel()
        seg = np.searchsorted(keys, (xq - lo + offset).ravel(), side="right").reshape(b, -1)
        seg += np.arange(b)[:, None]          # r * n + p knots precede → row r * (n + 1) + p
    else:
        start, count = grid
        # query i is past knot j from i = ceil(x_j - start) on: count those starts
        first = np.clip(np.ceil(xk - start), 0, count).astype(np.intp)
        first += (np.arange(b) * (count + 1))[:, None]
        seg = np.bincount(first.ravel(), minlength=b * (count + 1)).reshape(b, count + 1)
        seg = np.cumsum(seg[:, :count], axis=1)
        seg += (np.arange(b) * (n + 1))[:, None]
    seg = seg.ravel()
    base, c0, c1, c2, c3 = (np.take(table[k], seg).reshape(xq.shape) for k in range(5))
    d = xq - base
    y = c3 * d
    y += c2
    y *= d
    y += c1
    y *= d
    y += c0
    return y


def _pieces(xk: np.ndarray, yk: np.ndarray, m: np.ndarray) -> np.ndarray:
    """The (5, B, n + 1) table [base, c0, c1, c2, c3] of pchip_eval's pieces (slopes m)."""
    h = np.diff(xk, axis=1)
    delta = np.diff(yk, axis=1) / h
    m0, m1 = m[:, :-1], m[:, 1:]
    zero = np.zeros((xk.shape[0], 1))
    return np.stack([
        np.concatenate([xk[:, :1], xk[:, :-1], xk[:, -1:]], 1),
        np.concatenate([yk[:, :1], yk[:, :-1], yk[:, -1:]], 1),
        np.concatenate([m[:, :1], m0, m[:, -1:]], 1),
        np.concatenate([zero, (3 * delta - 2 * m0 - m1) / h, zero], 1),
        np.concatenate([zero, (m0 + m1 - 2 * delta) / (h * h), zero], 1)])


class GridSplines:
    """B monotone cubic Hermite splines (knots (B, n)) evaluated in float32 on integer grids.

    The warp's hot path: each line's pieces cover runs of consecutive grid points, so the piece
    coefficients are repeated run by run (np.repeat) instead of searched or gathered. Positions
    carry float32 rounding (about 1e-4 px at 2000 px), far below what the resampling resolves.
    """

    def __init__(self, xk: np.ndarray, yk: np.ndarray) -> None:
        self.knots = xk
        self.pieces = xk.shape[1] + 1
        self.coef = np.ascontiguousarray(_pieces(xk, yk, pchip_slopes(xk, yk)), np.float32)

    def runs(self, start: float, count: int, lines: slice = slice(None)) -> np.ndarray:
        """How many of the grid points start .. start + count - 1 fall in each piece (b, n + 1)."""
        first = np.clip(np.ceil(self.knots[lines] - start), 0, count).astype(np.intp)
        return np.diff(first, axis=1, prepend=0, append=count)

    def grid(self, start: float, count: int, lines: slice = slice(None),
             runs: Optional[np.ndarray] = None) -> np.ndarray:
        """Values (b, count) of the splines `lines` at start, start + 1, ..., float32."""
        if runs is None:
            runs = self.runs(start, count, lines)
        b = runs.shape[0]
        runs = runs.reshape(-1)
        base, c0, c1, c2, c3 = (np.repeat(self.coef[k, lines].reshape(-1), runs).reshape(b, count)
                                for k in range(5))
        np.subtract(np.arange(start, start + count, dtype=np.float32), base, out=base)
        c3 *= base
        c3 += c2
        c3 *= base
        c3 += c1
        c3 *= base
        c3 += c0
        return c3


def check_mesh(mesh: np.ndarray, width: int, height: int, name: str = "mesh") -> np.ndarray:
    """Validate a (rows, cols, 2) control mesh for a width x height image and return it as float64."""
    arr = np.asarray(mesh, np.float64)
    if arr.ndim != 3 or arr.shape[2] != 2 or arr.shape[0] < 2 or arr.shape[1] < 2:
        raise ValueError(f"{name} must be rows of [x, y] points, at least 2x2, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite coordinates")
    tol = BORDER_TOLERANCE
    checks = ((arr[:, 0, 0], 0.0, "left column x"), (arr[:, -1, 0], width, "right column x"),
              (arr[0, :, 1], 0.0, "top row y"), (arr[-1, :, 1], height, "bottom row y"))
    for values, want, what in checks:
        if np.any(np.abs(values - want) > tol):
            raise ValueError(f"{name}: boundary points stay fixed, so the {what} must be {want:g}")
    if np.any(np.diff(arr[:, :, 0], axis=1) <= 0):
        r, c = np.argwhere(np.diff(arr[:, :, 0], axis=1) <= 0)[0]
        raise ValueError(f"{name} is folded: row {r} is not increasing in x at columns {c}-{c + 1}")
    if np.any(np.diff(arr[:, :, 1], axis=0) <= 0):
        r, c = np.argwhere(np.diff(arr[:, :, 1], axis=0) <= 0)[0]
        raise ValueError(f"{name} is folded: column {c} is not increasing in y at rows {r}-{r + 1}")
    return arr


def check_mesh_pair(source: np.ndarray, target: np.ndarray, width: int, height: int) -> tuple:
    """Validate a source/destination mesh pair of equal size for one image."""
    src = check_mesh(source, width, height, "source mesh")
    dst = check_mesh(target, width, height, "target mesh")
    if src.shape != dst.shape:
        raise ValueError(f"meshes differ in size: source {src.shape[:2]}, target {dst.shape[:2]}")
    return src, dst


def scanline_knots(src: np.ndarray, dst: np.ndarray, rows: np.ndarray) -> tuple:
    """Pass 1's spline knots on scanlines rows (k,): intermediate x and source x, each (k, cols).

    The intermediate mesh takes x from the destination and y from the source mesh, so its
    vertical splines cross scanline y where the source mesh's columns do.
    """
    cols_y = src[:, :, 1].T
    ys = np.broadcast_to(rows, (cols_y.shape[0], rows.size))
    xs_at = pchip_eval(cols_y, src[:, :, 0].T, ys).T
    xi_at = pchip_eval(cols_y, dst[:, :, 0].T, ys).T
    _check_monotone(xi_at, "vertical splines of the intermediate mesh cross on a scanline")
    return xi_at, xs_at


def column_knots(src: np.ndarray, dst: np.ndarray, cols: np.ndarray) -> tuple:
    """Pass 2's spline knots on columns cols (k,): destination y and intermediate y, (k, rows)."""
    rows_x = dst[:, :, 0]
    xs = np.broadcast_to(cols, (rows_x.shape[0], cols.size))
    yi_at = pchip_eval(rows_x, src[:, :, 1], xs).T
    yd_at = pchip_eval(rows_x, dst[:, :, 1], xs).T
    _check_monotone(yd_at, "horizontal splines of the target mesh cross on a column")
    return yd_at, yi_at


def pass_maps_x(src: np.ndarray, dst: np.ndarray, rows: np.ndarray,
                xq: np.ndarray) -> np.ndarray:
    """First pass: source x for intermediate x positions xq (m,) on the scanlines rows (k,)."""
    xi_at, xs_at = scanline_knots(src, dst, rows)
    return pchip_eval(xi_at, xs_at, np.broadcast_to(xq, (rows.size, xq.size)), _grid(xq))


def pass_maps_y(src: np.ndarray, dst: np.ndarray, cols: np.ndarray, yq: np.ndarray) -> np.ndarray:
    """Second pass: intermediate y for destination y positions yq (m,) on the columns cols (k,)."""
    yd_at, yi_at = column_knots(src, dst, cols)
    return pchip_eval(yd_at, yi_at, np.broadcast_to(yq, (cols.size, yq.size)), _grid(yq))


def _grid(q: np.ndarray) -> Optional[tuple]:
    """(start, count) if q is start + arange(count) (what the passes query), else None."""
    q = np.asarray(q, np.float64)
    if q.ndim == 1 and q.size > 1 and np.all(np.diff(q) == 1.0):
        return float(q[0]), q.size
    return None


def _check_monotone(knots: np.ndarray, what: str) -> None:
    """Raise ValueError when the spline intercepts on a line are not strictly increasing."""
    if np.any(np.diff(knots, axis=1) <= 0):
        raise ValueError(f"folded mesh: {what}")


def _pad_lines(dest: np.ndarray, mode: str) -> None:
    """Fill the PAD_LOW / PAD_HIGH border entries of lines along axis 1 of dest: edge copies
    (CLAMP) or zeros (TRANSPARENT)."""
    inner = slice(PAD_LOW, dest.shape[1] - PAD_HIGH)
    if mode == "CLAMP":
        dest[:, :PAD_LOW] = dest[:, PAD_LOW:PAD_LOW + 1]
        dest[:, inner.stop:] = dest[:, inner.stop - 1:inner.stop]
    else:
        dest[:, :PAD_LOW] = 0.0
        dest[:, inner.stop:] = 0.0


def block_rows(width: int) -> int:
    """Output lines per block of a pass over an image `width` pixels wide (see BLOCK_PIXELS)."""
    return max(ROW_BLOCK, BLOCK_PIXELS // max(width, 1))


def mesh_warp(image: np.ndarray, source_mesh: np.ndarray, target_mesh: np.ndarray,
              border: str = "CLAMP", scratch: Optional[Scratch] = None,
              out: Optional[np.ndarray] = None) -> np.ndarray:
    """Warp image so that its source_mesh features move to target_mesh (two passes, x then y).

    Both passes run on blocks of output rows (block_rows) in the image's own (H, W, C) layout:
    pass 1 reads along each source row, pass 2 down the columns of the intermediate image, each
    output pixel a box filter over its mapped interval (box_taps, gather_taps). `scratch` lends the
    blocks' work arrays (a sequence passes one for all its frames: see sample.Scratch). `out` (C-contiguous
    float32 of the image's shape) receives the result instead of a new array; the pass-1 image is a kept one
    (sample.FRAME_ARRAYS).
    """
    mode = check_border(border)
    h, w, c = image.shape
    src, dst = check_mesh_pair(source_mesh, target_mesh, w, h)
    if np.array_equal(src, dst):
        if out is None:
            return image.copy()
        out = check_out(out, image.shape, image)
        np.copyto(out, image)
        return out
    image = np.asarray(image, np.float32)
    out = check_out(out, (h, w, c), image)
    with worker_pool() as pool, _pass_one_image(h, w, c) as tmp:
        _two_passes(image, src, dst, mode, pool, scratch or Scratch(), tmp, out)
    return out


def mesh_dissolve(source: np.ndarray, target: np.ndarray, source_mesh: np.ndarray, target_mesh: np.ndarray,
                  mid_mesh: np.ndarray, tau: float, border: str = "CLAMP",
                  finish: Optional[Callable[[np.ndarray], None]] = None,
                  scratch: Optional[Scratch] = None, out: Optional[np.ndarray] = None) -> np.ndarray:
    """mesh_warp(source, source_mesh, mid_mesh)·(1 - τ) + mesh_warp(target, target_mesh, mid_mesh)·τ, bit for bit
    as frames.cross_dissolve mixes the two warps, with the mix in pass 2's blocks: the warped images are never
    stored whole and one pass-1 image serves both warps in turn (two 33 MB images at 1080p instead of five, and
    no separate dissolve pass). `finish` runs on each finished block of output rows in place (the linear-light
    encode), `scratch` lends the work arrays, `out` (C-contiguous float32 of the images' shape) receives the frame
    instead of a new array.

    Fewer large arrays matter most under jemalloc (Debian's Blender links it): it returns arrays of 8 MiB and
    more to the system when they are freed, so each is page-faulted in anew (sample.shared_pool). So the pass-1
    image is a kept one (sample.FRAME_ARRAYS) and, with `out`, a frame allocates nothing of that size."""
    if source.shape != target.shape:
        raise ValueError(f"cross-dissolve needs equal image shapes, got {source.shape} and {target.shape}")
    mode = check_border(border)
    h, w, c = source.shape
    pairs = [check_mesh_pair(mesh, mid_mesh, w, h) for mesh in (source_mesh, target_mesh)]
    tau32 = np.float32(tau)
    out = check_out(out, (h, w, c), source, target)
    scratch = scratch or Scratch()
    warped = [not np.array_equal(mesh, mid) for mesh, mid in pairs]
    with worker_pool() as pool, (_pass_one_image(h, w, c) if any(warped) else nullcontext()) as tmp:
        for k, (image, (mesh, mid)) in enumerate(zip((source, target), pairs)):
            image = np.asarray(image, np.float32)
            mix = (np.float32(1.0) - tau32 if k == 0 else tau32, k == 1, finish if k == 1 else None)
            if not warped[k]:
                _mix_rows(image, out, mix, pool, scratch)
                continue
            _two_passes(image, mesh, mid, mode, pool, scratch, tmp, out, mix)
    return out


def _pass_one_image(h: int, w: int, c: int):
    """A lease (context manager) of the pass-1 image of an h x w x c warp, padded in y for pass 2's taps: kept from
    frame to frame in sample.FRAME_ARRAYS (a fresh 33 MB array per frame page-faulted in anew under jemalloc)."""
    return FRAME_ARRAYS.lease("pass_one", (PAD_LOW + h + PAD_HIGH, w, c))


def _mixed_block(dest: np.ndarray, mix: Optional[tuple], scratch: Scratch) -> np.ndarray:
    """Where a pass-2 block of output rows `dest` (M, C) is resampled: dest itself, or with mix = (weight, add,
    finish) and add set, a work array that _mix_block adds into dest."""
    return scratch.get("mesh_mixed", dest.shape) if mix is not None and mix[1] else dest


def _mix_block(block: np.ndarray, dest: np.ndarray, rows: np.ndarray, mix: Optional[tuple]) -> None:
    """Weigh a resampled block (mix = (weight, add, finish)), add it into dest if add, then finish the output rows
    (the same float32 operations as frames.cross_dissolve)."""
    if mix is None:
        return
    weight, add, finish = mix
    block *= weight
    if add:
        dest += block
    if finish is not None:
        finish(rows)


def _mix_rows(image: np.ndarray, out: np.ndarray, mix: tuple, pool: Optional[ThreadPoolExecutor],
              scratch: Scratch) -> None:
    """mesh_dissolve's part of an image its mesh leaves in place: the image's rows weighed (and added) into out."""
    h, w, c = image.shape
    step = block_rows(w)

    def block(r0: int) -> None:
        """Mix rows r0 .. r0 + step."""
        with scratch.lease():
            dest = out[r0:r0 + step].reshape(-1, c)
            into = _mixed_block(dest, mix, scratch)
            into[...] = image[r0:r0 + step].reshape(-1, c)
            _mix_block(into, dest, out[r0:r0 + step], mix)

    for_blocks(block, range(0, h, step), pool)


def _two_passes(image: np.ndarray, src: np.ndarray, dst: np.ndarray, mode: str,
                pool: Optional[ThreadPoolExecutor], scratch: Scratch, tmp: np.ndarray, out: np.ndarray,
                mix: Optional[tuple] = None) -> None:
    """mesh_warp's two passes on the pool's threads into out, through the pass-1 image tmp (_pass_one_image); pass
    2's splines are set up beside pass 1. mix = (weight, add, finish): each pass-2 block is weighed, added into out
    if add (else written), and finish run on its output rows (mesh_dissolve)."""
    h, w, c = image.shape

    def setup_y() -> GridSplines:
        """Pass 2's splines (ValueError for a mesh whose splines cross)."""
        return GridSplines(*column_knots(src, dst, np.arange(w) + 0.5))

    later = pool.submit(setup_y) if pool is not None else None
    split_x = GridSplines(*scanline_knots(src, dst, np.arange(h) + 0.5))
    runs_x = split_x.runs(0.0, w + 1)
    split_y = setup_y() if later is None else None
    wide = PAD_LOW + w + PAD_HIGH
    step = block_rows(w)
    tmp_flat = tmp.reshape(-1, c)

    def pass_x(r0: int) -> None:
        """Resample source rows r0 .. r0 + step along x into tmp, in a store of the scratch."""
        with scratch.lease():
            resample_x(r0)

    def resample_x(r0: int) -> None:
        """Resample source rows r0 .. r0 + step along x into tmp."""
        r1 = min(h, r0 + step)
        edges = split_x.grid(0.0, w + 1, slice(r0, r1), runs_x[r0:r1])   # (rows, w + 1)
        cell, weights = box_taps(edges[:, :-1], edges[:, 1:])
        dest = tmp_flat[(PAD_LOW + r0) * w:(PAD_LOW + r1) * w]
        if weights.shape[0] > MAX_TAPS:
            planes = np.moveaxis(image[r0:r1], 2, 0)
            dest[:] = resample_planes(planes, edges, mode).transpose(1, 2, 0).reshape(-1, c)
            return
        rows = scratch.get("padded_rows", (r1 - r0, wide, c))
        rows[:, PAD_LOW:PAD_LOW + w] = image[r0:r1]
        _pad_lines(rows, mode)
        first = np.clip(cell, -PAD_LOW, w).astype(np.int32)
        first += (np.arange(r1 - r0, dtype=np.int32) * np.int32(wide) + np.int32(PAD_LOW))[:, None]
        gather_taps(rows.reshape(-1, c), first, 1, weights, dest, scratch)

    for_blocks(pass_x, range(0, h, step), pool)
    if later is not None:
        split_y = later.result()
    _pad_lines(tmp.transpose(1, 0, 2), mode)
    column = np.arange(w, dtype=np.int32) + np.int32(PAD_LOW * w)
    columns = []                                       # the fallback's (C, W, H) copy of tmp
    lock = threading.Lock()

    def pass_y(r0: int) -> None:
        """Resample output rows r0 .. r0 + step down the columns of tmp, in a store of the scratch."""
        with scratch.lease():
            resample_y(r0)

    def resample_y(r0: int) -> None:
        """Resample output rows r0 .. r0 + step down the columns of tmp."""
        r1 = min(h, r0 + step)
        edges = split_y.grid(float(r0), r1 - r0 + 1)                   # (w, rows + 1)
        down = np.ascontiguousarray(edges.T)
        cell, weights = box_taps(down[:-1], down[1:])
        dest = out[r0:r1].reshape(-1, c)
        into = _mixed_block(dest, mix, scratch)
        if weights.shape[0] > MAX_TAPS:
            with lock:
                if not columns:
                    columns.append(np.ascontiguousarray(tmp[PAD_LOW:PAD_LOW + h].transpose(2, 1, 0)))
            into[:] = resample_planes(columns[0], edges, mode).transpose(2, 1, 0).reshape(-1, c)
        else:
            first = np.clip(cell, -PAD_LOW, h).astype(np.int32)
            first *= np.int32(w)
            first += column
            gather_taps(tmp_flat, first, w, weights, into, scratch)
        _mix_block(into, dest, out[r0:r1], mix)

    for_blocks(pass_y, range(0, h, step), pool)


def mesh_source_coords(width: int, height: int, source_mesh: np.ndarray,
                       target_mesh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Source position (sx, sy), each (H, W) float32, that the two-pass warp reads for each pixel.

    Composes the two 1D mappings as the passes do: pixel (x, y) takes row y' = G_x(y) of the
    intermediate image, whose rows j took column F_j(x) of the source; between two rows F is
    interpolated linearly in y', as pass 2's linear resampling mixes them. One bilinear lookup at
    this position stands for the two resamplings (what the compositor's Map UV node reads).
    """
    src, dst = check_mesh_pair(source_mesh, target_mesh, width, height)
    cols = np.arange(width) + 0.5
    rows = np.arange(height) + 0.5
    yi = pass_maps_y(src, dst, cols, rows).T                       # (H, W) intermediate y
    fx = pass_maps_x(src, dst, rows, cols)                         # (H, W) source x per row
    fj = np.clip(yi - 0.5, 0.0, height - 1.0)
    j0 = np.minimum(fj.astype(np.int64), max(height - 2, 0))
    t = fj - j0
    j1 = np.minimum(j0 + 1, height - 1)
    xcol = np.arange(width)[None, :]
    sx = fx[j0, xcol] * (1.0 - t) + fx[j1, xcol] * t
    return sx.astype(np.float32), yi.astype(np.float32)

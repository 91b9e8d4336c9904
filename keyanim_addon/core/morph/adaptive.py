"""The Beier-Neely field computed exactly on a node grid and interpolated where that is accurate.

Where each pixel reads the source is computed exactly every SPACING pixels (two nodes more beyond
every edge) and interpolated between the nodes by separable four-point Lagrange cubics. A cell
of SPACING x SPACING pixels keeps the interpolation only when both hold:
- the fourth differences of the nodes about it (centred on its nodes, over its 4 tap rows and
  columns), times ERROR_FACTOR, sum (x plus y, largest coordinate) to at most the tolerance;
- no line passes within NEAR_CELLS cells of it (on a line the field has a kink and changes
  within a few pixels, between the nodes).
Every pixel of any other cell is computed exactly. For a smooth field the four-point error is at
most Δ⁴/43 (mid-cell); ERROR_FACTOR 1/12 kept the largest error of the interpolated cells at
0.38-0.68 of the tolerance over 8 line sets (3 to 40 lines, 512² to 1080p, a from 0.01 to 5, b
from 1 to 8, p from 0 to 1), measured against the exact field pixel by pixel. Catmull-Rom
cubics needed twice the exact cells for the same margin (their error is third order).

Why it is safe for the image: a position error of e pixels per coordinate moves a bilinear
sample by at most 2e times the largest step between neighbouring pixels, so the default
tolerance of 1/512 keeps every output value within 1/256 of the exact warp for images in [0, 1].
"""
from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Optional

import numpy as np
from numpy.lib.stride_tricks import as_strided, sliding_window_view

from . import sample as morph_sample
from .sample import for_blocks

SPACING = 4
"""Pixels between the nodes (1080p, 20 lines: 6.5 % of the pixels are nodes, 14 % computed
exactly; spacing 8 needed most cells exact)."""

ERROR_FACTOR = 1.0 / 12
"""Interpolation error estimate per unit of fourth difference of the node values."""

NEAR_CELLS = 1.0
"""Cells within this many cell widths of a line are computed exactly."""

DEFAULT_TOLERANCE = 1.0 / 512
"""Pixels of position error allowed per coordinate (0: the exact field everywhere)."""

MAX_TOLERANCE = 1.0
"""The largest tolerance accepted, in pixels (beyond it the bound on the image says little)."""

EXACT_CHUNK = 24576
"""Pixels per pass of the exactly computed ones (as many as a block of rows of the warp)."""


def check_tolerance(tolerance: float) -> float:
    """The tolerance as a float, or ValueError when it is not a number in [0, MAX_TOLERANCE]."""
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float, np.floating)):
        raise ValueError(f"tolerance must be a number of pixels, got {tolerance!r}")
    tol = float(tolerance)
    if not (np.isfinite(tol) and 0.0 <= tol <= MAX_TOLERANCE):
        raise ValueError(f"tolerance must lie in [0, {MAX_TOLERANCE}] pixels (0 = exact), got {tolerance}")
    return tol


def cubic_weights(t: np.ndarray) -> np.ndarray:
    """The four-point Lagrange tap weights (4, n) float32 of nodes -1, 0, 1, 2 at fractions t in
    [0, 1) of the cell between nodes 0 and 1."""
    t = np.asarray(t, np.float64)
    return np.stack([-t * (t - 1) * (t - 2) / 6, (t + 1) * (t - 1) * (t - 2) / 2,
                     -(t + 1) * t * (t - 2) / 2, (t + 1) * t * (t - 1) / 6]).astype(np.float32)


def near_cells(lines: np.ndarray, cells: tuple[int, int], x0: float, y0: float,
               reach: float) -> np.ndarray:
    """(rows, cols) bools: cells of SPACING pixels (the first pixel at x0, y0) that some segment
    passes within `reach` pixels of (measured from the cell's nearest pixel, conservatively)."""
    g = SPACING
    rows, cols = cells
    out = np.zeros(cells, bool)
    centre = (g - 1) / 2.0
    reach = reach + centre * np.sqrt(2.0)
    for x1, y1, x2, y2 in np.asarray(lines, np.float64):
        lo_x = int(np.floor((min(x1, x2) - reach - x0 - centre) / g))
        hi_x = int(np.ceil((max(x1, x2) + reach - x0 - centre) / g))
        lo_y = int(np.floor((min(y1, y2) - reach - y0 - centre) / g))
        hi_y = int(np.ceil((max(y1, y2) + reach - y0 - centre) / g))
        cx = np.arange(max(lo_x, 0), min(hi_x, cols - 1) + 1)
        cy = np.arange(max(lo_y, 0), min(hi_y, rows - 1) + 1)
        if not (cx.size and cy.size):
            continue
        px = (x0 + cx * g + centre)[None, :] - x1
        py = (y0 + cy * g + centre)[:, None] - y1
        dx, dy = x2 - x1, y2 - y1
        s = np.clip((px * dx + py * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        near = np.hypot(px - s * dx, py - s * dy) <= reach
        out[cy[0]:cy[-1] + 1, cx[0]:cx[-1] + 1] |= near
    return out


def estimate_error(nodes: np.ndarray, ncy: int, ncx: int) -> np.ndarray:
    """Per cell (ncy, ncx) the sum over x and y of the largest fourth difference of the node
    values (planes, ncy + 5, ncx + 5) centred on the cell's two nodes, over its 4 tap rows
    (columns): ERROR_FACTOR times it estimates the interpolation error."""
    fourth_x = np.abs(np.diff(nodes, 4, axis=2)).max(axis=0)     # (ncy + 5, ncx + 1)
    fourth_x = np.maximum(fourth_x[:, :-1], fourth_x[:, 1:])
    fourth_y = np.abs(np.diff(nodes, 4, axis=1)).max(axis=0)     # (ncy + 1, ncx + 5)
    fourth_y = np.maximum(fourth_y[:-1], fourth_y[1:])
    est = np.maximum.reduce([fourth_x[1 + k:1 + k + ncy] for k in range(4)])
    est += np.maximum.reduce([fourth_y[:, 1 + k:1 + k + ncx] for k in range(4)])
    return est


def _share(count: int, most: int) -> int:
    """Items per block: at most `most`, and few enough that every thread gets two blocks."""
    return max(1, min(most, -(-count // (2 * morph_sample.THREADS))))


class AdaptiveField:
    """The source positions of a width x height grid of pixels at x0 + i, y0 + j, for a FieldPlan.

    Built once per frame (nodes, their x-interpolated rows and the cells to compute exactly);
    `rows` then gives any band of output rows, from several threads at once.
    """

    def __init__(self, plan, width: int, height: int, x0: float, y0: float, tolerance: float,
                 pool: Optional[ThreadPoolExecutor] = None, node_rows: Optional[np.ndarray] = None) -> None:
        """Compute the nodes, decide cell by cell where the interpolation is accurate enough, and
        compute the other cells' pixels. `node_rows` (of node_rows_shape) is filled with the x-interpolated
        node rows instead of a new array (the feature warp lends a kept one: sample.FrameArrays)."""
        g = SPACING
        self.plan, self.width, self.height, self.x0, self.y0 = plan, width, height, x0, y0
        ncy, ncx = self.cells = -(-height // g), -(-width // g)
        shape = self.node_rows_shape(plan, width, height)
        if node_rows is None:
            node_rows = np.empty(shape, np.float32)
        elif node_rows.shape != shape or node_rows.dtype != np.float32:
            raise ValueError(f"node_rows must be float32 of shape {shape}, got {node_rows.dtype} {node_rows.shape}")
        self.node_rows = node_rows
        nodes = self._nodes(pool)
        self.exact = estimate_error(nodes, ncy, ncx) * ERROR_FACTOR > tolerance
        self.exact |= near_cells(plan.dest_lines, (ncy, ncx), x0, y0, NEAR_CELLS * g)
        self._exact_pixels(pool)
        self._local = threading.local()
        self._weights_y = np.ascontiguousarray(cubic_weights(np.arange(g) / g).T)   # (g, 4)

    @staticmethod
    def node_rows_shape(plan, width: int, height: int) -> tuple:
        """The shape of the node rows of a width x height field: (2 * sets, ncy + 5, width)."""
        return (2 * plan.count, -(-height // SPACING) + 5, width)

    def _nodes(self, pool: Optional[ThreadPoolExecutor]) -> np.ndarray:
        """The exact field at the nodes (2 * sets, ncy + 5, ncx + 5); fills node_rows with the nodes
        interpolated along x to every pixel column."""
        g, plan, width = SPACING, self.plan, self.width
        ncy, ncx = self.cells
        gx = self.x0 + (np.arange(ncx + 5) - 2.0) * g     # cell c lies between nodes c + 2 and c + 3
        gy = self.y0 + (np.arange(ncy + 5) - 2.0) * g
        planes = 2 * plan.count
        nodes = np.empty((planes, gy.size, gx.size), np.float32)
        weights_x = cubic_weights(np.arange(g) / g)
        step = _share(gy.size, max(1, EXACT_CHUNK // gx.size))

        def node_block(r0: int) -> None:
            """Nodes of rows r0 .. r0 + step, and their interpolation along x."""
            sl = slice(r0, min(gy.size, r0 + step))
            nodes[:, sl] = plan.grid(gx, gy[sl])
            # per cell the 4 nodes times the (4, g) tap weights: a matmul on a window view
            taps = sliding_window_view(nodes[:, sl, 1:], 4, axis=2)[:, :, :ncx]
            row = np.matmul(taps, weights_x).reshape(planes, -1, ncx * g)
            self.node_rows[:, sl] = row[:, :, :width]

        for_blocks(node_block, range(0, gy.size, step), pool)
        return nodes

    def _exact_pixels(self, pool: Optional[ThreadPoolExecutor]) -> None:
        """List the pixels of the exact cells, cell row by cell row, and compute the field there.

        Up front in large chunks, not block by block: fewer, longer numpy calls share the threads
        better (each call holds the interpreter lock while it starts)."""
        g = SPACING
        cy, cx = (c.astype(np.int32) for c in np.nonzero(self.exact))
        py = ((cy * np.int32(g))[:, None] + np.repeat(np.arange(g, dtype=np.int32), g)).ravel()
        px = ((cx * np.int32(g))[:, None] + np.tile(np.arange(g, dtype=np.int32), g)).ravel()
        inside = (py < self.height) & (px < self.width)
        self._exact_y, self._exact_x = py[inside], px[inside]
        self._cell_starts = np.searchsorted(self._exact_y, np.arange(self.cells[0] + 1) * g)
        self._exact_values = np.empty((2 * self.plan.count, self._exact_y.size), np.float32)
        chunk = _share(self._exact_y.size, EXACT_CHUNK)

        def exact_chunk(p0: int) -> None:
            """The exact field at the listed pixels p0 .. p0 + chunk."""
            sl = slice(p0, p0 + chunk)
            self._exact_values[:, sl] = self.plan.points(self.x0 + self._exact_x[sl],
                                                         self.y0 + self._exact_y[sl])

        for_blocks(exact_chunk, range(0, self._exact_y.size, chunk), pool)

    @property
    def exact_share(self) -> float:
        """The share of the pixels computed exactly."""
        return self._exact_y.size / (self.width * self.height)

    def rows(self, j0: int, j1: int) -> np.ndarray:
        """Source positions of the pixel rows j0 .. j1 (j0 a multiple of SPACING):
        (2 * sets, j1 - j0, width), per line set sx then sy. The array is this thread's, valid
        until its next call."""
        g = SPACING
        if j0 % g or not 0 <= j0 < j1 <= self.height:
            raise ValueError(f"rows {j0}..{j1} must start on a multiple of {g} inside 0..{self.height}")
        c0, c1 = j0 // g, -(-j1 // g)
        rows = self.node_rows[:, c0 + 1:]
        shape = (rows.shape[0], c1 - c0, g, self.width)
        # per cell row the (g, 4) tap weights times its 4 node rows: a matmul on a window view
        # (BLAS, single-threaded at this size), 1.5x faster than four broadcast passes
        s0, s1, s2 = rows.strides
        taps = as_strided(rows, (shape[0], shape[1], 4, self.width), (s0, s1, s1, s2), writeable=False)
        out = np.matmul(self._weights_y, taps, out=self._work(shape))
        out = out.reshape(shape[0], -1, self.width)[:, :j1 - j0]
        first, last = self._cell_starts[c0], self._cell_starts[c1]
        if last > first:
            py, px = self._exact_y[first:last], self._exact_x[first:last]
            values = self._exact_values[:, first:last]
            if j1 % g and j1 < self.height:
                keep = py < j1
                py, px, values = py[keep], px[keep], values[:, keep]
            flat = (py - j0) * self.width + px
            for plane, value in zip(out, values):
                np.put(plane, flat, value)
        return out

    def _work(self, shape: tuple) -> np.ndarray:
        """This thread's interpolation array of `shape` (reused: fresh ones cost page faults)."""
        work = getattr(self._local, "work", None)
        if work is None or work.shape != shape:
            work = self._local.work = np.empty(shape, np.float32)
        return work

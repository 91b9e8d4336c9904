"""Image sampling for the morphs: pixel conversion, bilinear lookups and 1D area resampling.

Coordinates are continuous pixel coordinates with the origin at the image's top-left corner,
x to the right, y down: pixel (row j, column i) covers [i, i+1) x [j, j+1), its centre is
(i + 0.5, j + 0.5). Images are float32 arrays of shape (H, W, C).
"""
from __future__ import annotations

import math
import os
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Callable, Iterable, Iterator, Optional

import numpy as np

BORDERS = ("CLAMP", "TRANSPARENT")
MAX_PIXELS = 1 << 27
"""Largest image (about 134 Mpixel) the core accepts; bigger ones are refused before allocating."""


THREADS = int(os.environ.get("KEYANIM_MORPH_THREADS", str(min(os.cpu_count() or 1, 8))))
"""Worker threads for blocks of rows (numpy releases the GIL in its element-wise loops, np.take
and np.einsum). One per core by default (at most 8): 2 threads make a 1080p feature frame 1.7x
and a mesh warp 1.2x faster on 2 idle cores. The products are np.einsum, not BLAS matmul, so
that BLAS's own threads do not compete with these (that made 2 threads 3x slower)."""


_POOL: Optional[ThreadPoolExecutor] = None
_POOL_SIZE = 0
_POOL_LOCK = threading.Lock()
_WORKER = threading.local()


def _mark_worker() -> None:
    """Initializer of the shared pool's threads: they run blocks, never wait on the pool themselves."""
    _WORKER.busy = True


def shared_pool() -> Optional[ThreadPoolExecutor]:
    """The process's pool of THREADS worker threads, made on first use and kept (None with one thread, or when
    called from one of its own threads, whose work then runs serially: a block waiting on the pool it runs in
    could wait for ever).

    Kept, not made per frame: with jemalloc, the allocator Blender links (Debian's 4.3 does), every new thread
    starts on fresh arenas, so a frame's blocks on a new pool faulted in fresh pages for their temporaries:
    7,400 (feature) and 23,500 (mesh) page faults per 1080p frame against 1,550 and 4,900 on kept threads,
    CPU 252 -> 229 ms and 431 -> 320 ms (Debian's python3 with jemalloc preloaded; glibc's malloc reuses the
    memory either way: 9 and 18 faults)."""
    global _POOL, _POOL_SIZE
    if THREADS == 1 or getattr(_WORKER, "busy", False):
        return None
    with _POOL_LOCK:
        if _POOL is None or _POOL_SIZE != THREADS:          # THREADS changed (tests, the benchmark's one thread)
            if _POOL is not None:
                _POOL.shutdown(wait=False)
            _POOL = ThreadPoolExecutor(THREADS, thread_name_prefix="keyanim-morph", initializer=_mark_worker)
            _POOL_SIZE = THREADS
        return _POOL


@contextmanager
def worker_pool() -> Iterator[Optional[ThreadPoolExecutor]]:
    """The worker threads for several for_blocks calls in a row (shared_pool; None with one thread): room for
    set-up work beside a pass (see mesh_warp)."""
    yield shared_pool()


def for_blocks(work: Callable[[int], None], starts: Iterable[int],
               pool: Optional[ThreadPoolExecutor] = None) -> None:
    """Run work(start) for every block start, on the threads of `pool` (shared_pool if None; serially with one
    thread or inside a worker); blocks must write disjoint rows."""
    starts = list(starts)
    workers = pool if pool is not None else shared_pool()
    if workers is None or len(starts) < 2:
        for s in starts:
            work(s)
        return
    for _ in workers.map(work, starts):
        pass


_FANCY: dict = {}
_FANCY_LOCK = threading.Lock()


def fancy_gathers_faster(dtype) -> bool:
    """True if this numpy build gathers items of dtype (float32 values, 16-byte complex128 pixels) faster by fancy
    indexing than by np.take with out= (mode "wrap"), timed once per process on a coherent gather as a warp's
    (each of 16,384 items read from within 8 of its own place in a 16,384-item table: the fastest of 11
    alternating runs each, about 1 ms). Fancy over np.take, load 2-3: Debian's 4.3 0.70-0.74 (pixels) and 0.43
    (values), the wheel and Debian's 5.2 1.55-1.70; a random gather from a 1 MB table (memory-bound) split
    4.3's pixels 0.55-1.12 and once picked fancy indexing in 5.2.

    Which is faster depends on the build, not on numpy's version: Debian's numpy 2.2.4 (-O2, Blender 4.3)
    takes 2.9 ns a float32 and 3.0 ns a pixel with np.take, 1.0-1.2 and 1.9 ns by fancy indexing; the bpy
    wheel's 1.26.4 and Debian's 2.4.6 (Blender 5.2) take 0.5-0.6 and 1.1 ns with np.take, 0.8-1.1 and 1.9 ns by
    fancy indexing. Both gather the same bits."""
    key = np.dtype(dtype).str
    with _FANCY_LOCK:
        if key not in _FANCY:
            rng = np.random.default_rng(0)
            table = rng.random(16384).astype(dtype)
            index = np.clip(np.arange(table.size) + rng.integers(-8, 9, table.size), 0, table.size - 1).astype(np.intp)
            out = np.empty(index.size, dtype)
            best = [float("inf"), float("inf")]
            for _ in range(11):
                for k in range(2):
                    start = time.perf_counter()
                    if k:
                        out[...] = table[index]
                    else:
                        np.take(table, index, out=out, mode="wrap")
                    best[k] = min(best[k], time.perf_counter() - start)
            _FANCY[key] = best[1] < best[0]
        return _FANCY[key]


def values_of(table: np.ndarray, index: np.ndarray, out: np.ndarray) -> np.ndarray:
    """table[index] for a 1-D float32 table and intp indices inside it: a new array where this numpy build gathers
    faster by fancy indexing (fancy_gathers_faster; the caller writes its result where it wants it, saving the copy),
    else np.take into `out` and `out`."""
    if fancy_gathers_faster(np.float32):
        return table[index]
    # mode="wrap" reads as "clip" does for indices inside the table, faster; the default buffers `out` (2x slower)
    np.take(table, index, out=out, mode="wrap")
    return out


def rows_of(flat: np.ndarray, index: np.ndarray, out: np.ndarray) -> np.ndarray:
    """flat[index] for C-contiguous float32 (N, C) rows and intp indices inside flat: a new array where this numpy
    build gathers RGBA pixels faster by fancy indexing (fancy_gathers_faster; the caller writes its result where it
    wants it, so the gather's copy into a block is saved: Debian's 2.2.4 takes 1.1 ns a pixel for the new array, 1.8
    into a block, 3.0 with np.take), else np.take into `out` (C-contiguous (M, C)) and `out`."""
    if flat.shape[1] == 4 and flat.flags.c_contiguous and fancy_gathers_faster(np.complex128):
        return flat.view(np.complex128).reshape(-1)[index].view(np.float32).reshape(-1, 4)
    np.take(flat, index, axis=0, out=out, mode="wrap")
    return out


def check_border(border: str) -> str:
    """Return the border mode in upper case, or raise ValueError naming the allowed ones."""
    mode = str(border).upper()
    if mode not in BORDERS:
        raise ValueError(f"border must be one of {BORDERS}, not {border!r}")
    return mode


def to_float_image(image: np.ndarray) -> np.ndarray:
    """Convert 8/16-bit integer or float pixels, gray, RGB or RGBA, to a float32 (H, W, C) image."""
    arr = np.asarray(image)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 2, 3, 4) or min(arr.shape[:2]) < 1:
        raise ValueError(f"an image must be (H, W) or (H, W, 1..4) pixels, got shape {arr.shape}")
    if arr.shape[0] * arr.shape[1] > MAX_PIXELS:
        raise ValueError(f"image of {arr.shape[1]}x{arr.shape[0]} pixels is larger than the "
                         f"{MAX_PIXELS} pixels the morph core handles in memory")
    if arr.dtype == np.uint8:
        return arr.astype(np.float32) / np.float32(255.0)
    if arr.dtype == np.uint16:
        return arr.astype(np.float32) / np.float32(65535.0)
    if np.issubdtype(arr.dtype, np.floating):
        if not np.all(np.isfinite(arr)):
            raise ValueError("image contains NaN or infinite pixel values")
        return arr.astype(np.float32, copy=False)
    raise ValueError(f"unsupported pixel type {arr.dtype}: use uint8, uint16 or float")


def premultiply(image: np.ndarray) -> np.ndarray:
    """Straight RGBA → premultiplied (what warping and transparent borders need); others unchanged."""
    if image.shape[2] != 4:
        return image
    out = image.copy()
    out[..., :3] *= out[..., 3:]
    return out


def unpremultiply(image: np.ndarray) -> np.ndarray:
    """Premultiplied RGBA → straight (colour divided by alpha where alpha > 0)."""
    if image.shape[2] != 4:
        return image
    out = image.copy()
    alpha = out[..., 3:]
    np.divide(out[..., :3], alpha, out=out[..., :3], where=alpha > 0)
    return out


class Scratch:
    """Per-thread work arrays reused from block to block, by name.

    A fresh (pixels, 4) float32 temporary of a 23,000-pixel block is freshly mapped memory whose
    page faults took about half the time of a bilinear lookup; reused arrays stay in cache. The
    arrays live as long as the Scratch: make one per warp or per sequence, not per module.

    Each frame runs its blocks on a new pool of worker threads, so arrays kept per thread alone would be
    new memory on every frame of a sequence: a block that runs inside `with scratch.lease():` works in a
    store lent to it for the block and kept in the Scratch for the next block, of this frame or the next."""

    def __init__(self) -> None:
        """An empty store per thread, and no store to lend yet."""
        self._local = threading.local()
        self._free: list = []
        self._lock = threading.Lock()

    @contextmanager
    def lease(self) -> Iterator["Scratch"]:
        """Make this thread's get use a kept store until the block ends (then the store is kept again)."""
        with self._lock:
            store = self._free.pop() if self._free else {}
        previous = self._local.__dict__.get("arrays")
        self._local.arrays = store
        try:
            yield self
        finally:
            if previous is None:
                del self._local.arrays
            else:
                self._local.arrays = previous
            with self._lock:
                self._free.append(store)

    def get(self, name: str, shape: tuple, dtype=np.float32, zeroed: bool = False) -> np.ndarray:
        """This thread's array `name` of the given shape and dtype (contents undefined, or zero where it was made
        if `zeroed`): the start of the largest one asked for so far, so that a frame's smaller last block does not
        replace it."""
        store = self._local.__dict__.setdefault("arrays", {})
        size = math.prod(shape)
        arr = store.get(name)
        if arr is None or arr.size < size or arr.dtype != dtype:
            arr = store[name] = (np.zeros if zeroed else np.empty)(size, dtype)
        return arr[:size].reshape(shape)


class FrameArrays:
    """Whole-frame work arrays kept from one frame to the next, one per name (issue 23).

    Debian's Blender links jemalloc, which hands an array of 8 MiB or more back to the system when it is freed,
    so a frame that allocated its 33 MB (1080p RGBA float32) temporaries anew page-faulted them in on every
    frame. A frame leases its array by name instead: the same memory while the shape and dtype stay the same,
    a new array (the old one released) when they change. A name already leased (two frames at once, in two
    threads) gets a fresh array that is not kept. Kept at most: one array per name, the names being "pass_one"
    (the mesh warp's pass-1 image, (H + 11) x W x C float32: 33.5 MB at 1080p RGBA) and "node_rows" (the
    adaptive field's x-interpolated node rows of a one-sample feature frame, 4 x (ceil(H/4) + 5) x W float32:
    8.4 MB at 1080p); `release` drops them."""

    def __init__(self) -> None:
        """No arrays yet."""
        self._arrays: dict = {}
        self._busy: set = set()
        self._lock = threading.Lock()

    @contextmanager
    def lease(self, name: str, shape: tuple, dtype=np.float32) -> Iterator[np.ndarray]:
        """The kept array `name` of this shape and dtype (contents undefined) for the duration of the block."""
        shape, dtype = tuple(int(n) for n in shape), np.dtype(dtype)
        with self._lock:
            arr = None if name in self._busy else self._arrays.get(name)
            mine = name not in self._busy
            if mine:
                if arr is None or arr.shape != shape or arr.dtype != dtype:
                    self._arrays.pop(name, None)
                    arr = self._arrays[name] = np.empty(shape, dtype)
                self._busy.add(name)
        if not mine:
            arr = np.empty(shape, dtype)
        try:
            yield arr
        finally:
            if mine:
                with self._lock:
                    self._busy.discard(name)

    def kept_bytes(self) -> int:
        """Bytes held between frames."""
        with self._lock:
            return sum(a.nbytes for a in self._arrays.values())

    def release(self) -> None:
        """Drop the kept arrays that are not leased now."""
        with self._lock:
            for name in [n for n in self._arrays if n not in self._busy]:
                del self._arrays[name]


FRAME_ARRAYS = FrameArrays()
"""The process's kept whole-frame arrays (see FrameArrays)."""


def check_out(out: Optional[np.ndarray], shape: tuple, *inputs: np.ndarray) -> np.ndarray:
    """`out` if it can take a frame of this shape (C-contiguous float32, not overlapping an input), else
    ValueError naming it; a new array if out is None."""
    if out is None:
        return np.empty(shape, np.float32)
    if not isinstance(out, np.ndarray) or out.shape != tuple(shape) or out.dtype != np.float32 \
            or not out.flags.c_contiguous or not out.flags.writeable:
        raise ValueError(f"out must be a writable C-contiguous float32 array of shape {tuple(shape)}, got "
                         f"{getattr(out, 'dtype', type(out).__name__)} {getattr(out, 'shape', '')}")
    if any(np.may_share_memory(out, img) for img in inputs):
        raise ValueError("out must not overlap the input images")
    return out


def bilinear(image: np.ndarray, sx: np.ndarray, sy: np.ndarray, border: str = "CLAMP",
             out: np.ndarray | None = None, scratch: Scratch | None = None) -> np.ndarray:
    """Sample an (H, W, C) image bilinearly at continuous positions sx, sy (any equal shapes).

    CLAMP repeats the edge pixels outside the image; TRANSPARENT reads zeros there (for
    premultiplied RGBA: transparent black), fading over the half pixel beyond the edge centres.
    `out` (C-contiguous float32, sx.shape + (C,)) receives the result instead of a new array;
    `scratch` lends the work arrays (a warp's blocks reuse them).
    """
    mode = check_border(border)
    image = np.ascontiguousarray(image, np.float32)
    h, w, c = image.shape
    f32 = np.float32
    if mode == "TRANSPARENT":
        result = _bilinear_transparent(image, np.subtract(sx, f32(0.5), dtype=f32),
                                       np.subtract(sy, f32(0.5), dtype=f32))
        if out is None:
            return result
        out[...] = result
        return out
    shape = np.shape(sx)
    p = int(np.prod(shape))
    if out is None:
        out = np.empty(shape + (c,), f32)
    elif out.shape != shape + (c,) or out.dtype != f32 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous float32 array of shape {shape + (c,)}")
    # the lerps in float32 (a float64 operand would promote them), the pixel indices in intp (what a gather
    # indexes with; int32 ones np.take converts on every call)
    get = (scratch or Scratch()).get
    fx, fy, fx0, fy0 = get("fx", (p,)), get("fy", (p,)), get("fx0", (p,)), get("fy0", (p,))
    wx, wy = get("wx", (p, c)), get("wy", (p, c))
    tmp, bottom = get("tmp", (p, c)), get("bottom", (p, c))
    top = out.reshape(p, c)
    for f, pos, size, floor in ((fx, sx, w, fx0), (fy, sy, h, fy0)):
        np.subtract(np.reshape(pos, -1), f32(0.5), out=f)
        np.maximum(f, f32(0.0), out=f)
        np.minimum(f, f32(size - 1), out=f)
        np.floor(f, out=floor)
        f -= floor
    # each weight repeated over the channels: a (p, 1) operand broadcast over 4 channels runs
    # numpy's inner loop 4 elements at a time, 4x slower than contiguous (p, 4) multiplies
    for k in range(c):
        wx[:, k] = fx
        wy[:, k] = fy
    corners = _corner_indices(fx0, fy0, h, w, get)
    flat = image.reshape(h * w, c)
    # rows_of: np.take into the work arrays (mode="wrap" reads as "clip" for indices inside the image, faster), or,
    # where fancy indexing gathers faster (Debian's 4.3), its new arrays used as they come (copying them into the
    # work arrays made the 1080p feature frame slower there than np.take: 199 against 165 ms)
    left = rows_of(flat, corners[0], top)
    tmp = rows_of(flat, corners[1], tmp)
    tmp -= left
    tmp *= wx
    left += tmp
    bottom = rows_of(flat, corners[2], bottom)
    tmp = rows_of(flat, corners[3], tmp)
    tmp -= bottom
    tmp *= wx
    bottom += tmp
    bottom -= left
    bottom *= wy
    np.add(left, bottom, out=top)
    return out


MAGIC_PIXELS = 1 << 23
"""Images below this many pixels get their corner indices through float32 arithmetic (_corner_indices)."""

_MAGIC = np.float32(MAGIC_PIXELS)
_MAGIC_BITS = np.int64(int(_MAGIC.view(np.int32)))
_LITTLE = sys.byteorder == "little"


def _corner_indices(fx0: np.ndarray, fy0: np.ndarray, h: int, w: int, get) -> tuple:
    """The flat intp indices of the four corners (x0, y0), (x0 + 1, y0), (x0, y0 + 1), (x0 + 1, y0 + 1) of
    integer float32 positions fx0 in [0, w - 1], fy0 in [0, h - 1], for bilinear.

    A corner beyond the last column or row is any pixel of the image: bilinear's weight for it is exactly 0 there
    (x0 = w - 1 only where the clamped position is w - 1 itself), so the lerp a + (b - a)·0 returns a unchanged
    for finite pixels, as with the edge pixel read twice. So the neighbours are i00 + 1, + w and + w + 1, taken
    less h·w (negative indices count from the end for fancy indexing and np.take's mode "wrap"), always inside.

    The index y0·w + x0 is exact in float32 below 2**24; plus 2**23 its bits are those of 2**23 as a float32
    plus the index, so they are written into the low halves of int64 words whose high halves are zero and the
    constant subtracted: float32 adds and int64 ones, which numpy runs as SIMD loops in every build, instead of
    float-to-int and int32-to-intp casts and comparisons, which Debian's -O2 numpy 2.2.4 (Blender 4.3) runs 2-3x
    slower than the wheel's 1.26 (0.60 against 0.24 ns a value for float32 to int32). Index arithmetic per pixel,
    61,440-pixel block: 2.2 ns against 5.8 (Blender 4.3) and 3.8 (bpy wheel)."""
    p = fx0.size
    n = h * w
    if not (_LITTLE and h >= 2 and w >= 2 and n < MAGIC_PIXELS):
        x0, y0, dx = get("x0", (p,), np.int32), get("y0", (p,), np.int32), get("dx", (p,), np.int32)
        i00, i10, right = get("i00", (p,), np.intp), get("i10", (p,), np.intp), get("right", (p,), np.intp)
        i01, i11 = get("i01", (p,), np.intp), get("i11", (p,), np.intp)
        x0[...] = fx0
        y0[...] = fy0
        np.multiply(y0, np.int32(w), out=i00)
        i00 += x0
        np.less(y0, np.int32(h - 1), out=i10, casting="unsafe")
        i10 *= np.int32(w)
        i10 += i00
        np.less(x0, np.int32(w - 1), out=dx, casting="unsafe")     # 0 at the right edge
        np.add(i00, dx, out=i01)
        np.add(i10, dx, out=i11)
        return i00, i01, i10, i11
    bits = get("corner_bits", (p, 2), np.int32, zeroed=True)         # high halves stay zero
    low = bits.view(np.float32)[:, 0]
    np.multiply(fy0, np.float32(w), out=low)
    low += fx0
    low += _MAGIC
    i00 = bits.view(np.int64).reshape(p)
    i00 -= _MAGIC_BITS
    out = []
    for k, step in enumerate((1 - n, w - n, w + 1 - n)):
        corner = get(f"corner{k}", (p,), np.intp)
        np.add(i00, np.intp(step), out=corner)
        out.append(corner)
    return (i00, *out)


def _bilinear_transparent(image: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
    """Bilinear lookup at pixel-index positions with zero outside the image."""
    h, w, c = image.shape
    fx = np.clip(fx, np.float32(-1.0), np.float32(w))
    fy = np.clip(fy, np.float32(-1.0), np.float32(h))
    x0 = np.floor(fx).astype(np.int32)
    y0 = np.floor(fy).astype(np.int32)
    tx = fx - x0
    ty = fy - y0
    flat = image.reshape(h * w, c)
    out = np.zeros(fx.shape + (c,), np.float32)
    for oy, wy in ((0, 1 - ty), (1, ty)):
        yy = y0 + oy
        for ox, wx in ((0, 1 - tx), (1, tx)):
            xx = x0 + ox
            ok = (xx >= 0) & (xx < w) & (yy >= 0) & (yy < h)
            idx = (np.clip(yy, 0, h - 1) * w + np.clip(xx, 0, w - 1)).ravel()
            out += np.take(flat, idx, axis=0).reshape(out.shape) * (wx * wy * ok)[..., None]
    return out


def box_taps(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First source cell (float32, the shape of lo) and tap weights (K, lo.size) of box windows.

    Output pixel i averages the source, read as unit cells, over [lo[i], hi[i]] (hi >= lo), widened
    to one pixel about its centre where the window is narrower: the same filter as
    resample_planes (linear interpolation where a warp stretches, area averaging where it
    compresses), written as K weighted taps on consecutive cells, K = ceil(widest window) + 1.
    """
    f32 = np.float32
    width = np.subtract(hi, lo, dtype=f32)
    np.maximum(width, f32(1.0), out=width)
    start = np.add(hi, lo, dtype=f32)
    start -= width
    start *= f32(0.5)
    cell = np.floor(start)
    part = cell + f32(1.0)
    part -= start                                            # share of the first cell, (0, 1]
    inv = np.divide(f32(1.0), width)
    taps = int(np.ceil(width.max())) + 1
    inv = inv.reshape(-1)
    part = part.reshape(-1)
    rest = width.reshape(-1)
    weights = np.empty((taps, rest.size), f32)
    np.multiply(part, inv, out=weights[0])
    rest -= part
    for j in range(1, taps - 1):
        np.minimum(rest, f32(1.0), out=part)
        rest -= part
        np.multiply(part, inv, out=weights[j])
    np.multiply(rest, inv, out=weights[taps - 1])            # what is left is at most one cell
    return cell, weights


def gather_taps(source: np.ndarray, first: np.ndarray, step: int, weights: np.ndarray,
                out: np.ndarray, scratch: Scratch | None = None) -> None:
    """out (M, C) = sum over taps j of weights[j] * source[first + j * step] (source (N, C)).

    Tap by tap: one gather of whole pixels (16-byte chunks for RGBA float32; rows_of), times the tap's weights
    repeated over the channels, added up in tap order. About 2x faster than one gather of every tap and an
    np.einsum over them (whose (taps, M, C) temporary was fresh memory every block), with the same sums.
    """
    taps, m = weights.shape
    c = source.shape[1]
    get = (scratch or Scratch()).get
    cap = max(m, 1 << 16)                          # one size for every block: fresh arrays cost page faults
    index = get("taps_index", (cap,), np.intp)[:m]
    value = get("taps_value", (cap * c,))[:m * c].reshape(m, c)
    factor = get("taps_factor", (cap * c,))[:m * c].reshape(m, c)
    np.copyto(index, first.reshape(-1), casting="unsafe")
    for j in range(taps):
        if j:
            index += step
        into = out if j == 0 else value
        gathered = rows_of(source, index, into)       # the indices lie in the source
        for k in range(c):
            factor[:, k] = weights[j]
        np.multiply(gathered, factor, out=into)
        if j:
            out += value


def resample_rows(rows: np.ndarray, edges: np.ndarray, border: str = "CLAMP") -> np.ndarray:
    """Resample rows (B, n, C) so output pixel k averages the source over [edges[k], edges[k+1]].

    See resample_planes; this is the same on interleaved channels.
    """
    planes = np.ascontiguousarray(np.moveaxis(rows, 2, 0))
    return np.ascontiguousarray(np.moveaxis(resample_planes(planes, edges, border), 0, 2))


def resample_planes(planes: np.ndarray, edges: np.ndarray, border: str = "CLAMP") -> np.ndarray:
    """Resample rows of channel planes (C, B, n) to (C, B, m), output pixel k averaging the
    source over [edges[:, k], edges[:, k + 1]] (source pixel coordinates, edges (B, m + 1)).

    The source is read as piecewise constant (each pixel a unit cell) and averaged over the
    mapped pixel, widened to one pixel about its mapped centre where the warp stretches: a unit
    window over unit cells is linear interpolation, so stretching and translation sample
    linearly and compression averages the covered area (antialiasing, as in Fant's resampler).
    Channels lead so that every operation runs along long contiguous rows.
    """
    mode = check_border(border)
    planes = np.ascontiguousarray(planes, np.float32)       # once: np.take would copy per call
    c, b, n = planes.shape
    m = edges.shape[1] - 1
    f32 = np.float32
    # float32 and int32 throughout: an int64 or float64 operand would promote every pass
    prefix = np.empty((c, b, n + 1), np.float32)
    prefix[:, :, 0] = 0.0
    prefix[:, :, 1:] = np.cumsum(planes, axis=2, dtype=np.float64)
    e = np.asarray(edges, f32)
    xc = np.clip(e, f32(0.0), f32(n))
    k = np.minimum(xc.astype(np.int32), np.int32(n))
    frac = (xc - k.astype(f32)).ravel()                     # 0 where k = n
    row = np.arange(b, dtype=np.int32)[:, None]
    idx = (k + row * np.int32(n + 1)).ravel()
    at_edges = np.take(prefix.reshape(c, -1), idx, axis=1)
    np.minimum(k, np.int32(n - 1), out=k)                   # cell k (its value times 0 at k = n)
    k += row * np.int32(n)
    vals = np.take(planes.reshape(c, -1), k.ravel(), axis=1)
    vals *= frac
    at_edges += vals
    at_edges = at_edges.reshape(c, b, m + 1)
    if mode == "CLAMP":            # the edge pixels continue outside [0, n] (rarely needed)
        if e.min() < 0.0:
            at_edges += np.minimum(e, f32(0.0)) * planes[:, :, :1]
        if e.max() > n:
            at_edges += np.maximum(e - f32(n), f32(0.0)) * planes[:, :, -1:]
    width = np.diff(e, axis=1)
    narrow = np.abs(width) <= 1.0
    area = np.diff(at_edges, axis=2)
    area /= np.where(narrow, f32(1.0), width)
    centre = e[:, :-1] + e[:, 1:]
    centre *= f32(0.5)
    lin = _linear_planes(planes, centre, mode)
    np.copyto(area, lin, where=narrow)
    return area


def _linear_planes(planes: np.ndarray, pos: np.ndarray, mode: str) -> np.ndarray:
    """Linearly interpolate rows of planes (C, B, n) at continuous positions pos (B, m)."""
    c, b, n = planes.shape
    f32 = np.float32
    if mode == "TRANSPARENT":
        planes = np.pad(planes, ((0, 0), (0, 0), (1, 1)))
        f = pos + f32(0.5)
        n += 2
    else:
        f = pos - f32(0.5)
    f = np.clip(f, f32(0.0), f32(n - 1))
    k0 = f.astype(np.int32)
    t = f - k0.astype(f32)
    step = (k0 < n - 1).ravel().astype(np.int32)
    k0 += (np.arange(b, dtype=np.int32) * np.int32(n))[:, None]
    idx = k0.ravel()
    flat = planes.reshape(c, b * n)
    v0 = np.take(flat, idx, axis=1).reshape(c, b, -1)
    v1 = np.take(flat, idx + step, axis=1).reshape(c, b, -1)
    v1 -= v0
    v1 *= t
    v1 += v0
    return v1


def resize(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """Resize an (H, W, C) image to (height, width, C) by separable area resampling."""
    h, w, c = image.shape
    if (h, w) == (height, width):
        return image
    ex = np.linspace(0.0, w, width + 1)
    rows = resample_rows(image, np.broadcast_to(ex, (h, width + 1)))
    ey = np.linspace(0.0, h, height + 1)
    cols = np.ascontiguousarray(rows.transpose(1, 0, 2))
    out = resample_rows(cols, np.broadcast_to(ey, (width, height + 1)))
    return np.ascontiguousarray(out.transpose(1, 0, 2))

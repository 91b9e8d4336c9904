"""sRGB decode and encode for the linear-light morph, through interpolated lookup tables in blocks.

The exact curves (core.common.colour) cost a float32 power per value, about ten warps' worth of
time on a 1080p frame; here each value costs a few element-wise passes, two table reads and a
multiply-add on a block that stays in cache, on the warp's threads. The tables are the exact
curves evaluated in float64 and interpolated linearly. Decode (done once per image): 8192 cells of
the encoded value. Encode (done on every frame, fused into the warp's blocks): cells on the bit
pattern of u = v + offset, whose exponent and top 11 mantissa bits are the cell and whose other 12
bits its fraction, so the index and the fraction are integer shifts and masks (no square root, no
float-to-int64 conversion): 2048 cells per octave of u, fine where the curve is steep, the offset
(about 2**-9) putting 0 in the table and a node where the linear toe meets the power law (a kink a
cell would round off). Both stay as close to the exact curves on [0, 1] as the float32 power
functions of core.common.colour or closer (1.3e-7 decode, 7.9e-8 encode; measured in
tests/core/test_morph_light.py); values outside [0, 1] take those exact functions.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..common import colour
from .sample import Scratch, for_blocks, values_of, worker_pool

BLOCK_VALUES = 1 << 17
"""Values transformed at once (512 KiB of float32: a block's temporaries stay in cache)."""

ENCODE_BITS = 11
"""Mantissa bits of u = v + offset that pick the encode table's cell: 2048 cells per octave."""

_f32 = np.float32


def _table(curve: Callable[[np.ndarray], np.ndarray], cells: int, toe: float) -> tuple:
    """(values, slopes, cells per unit) of curve on a uniform grid of about `cells` cells over
    [0, 1], float32 tables one entry past 1, with a node where the linear toe meets the power law."""
    scale = np.floor(toe * cells) / toe
    grid = np.arange(int(np.ceil(scale)) + 2) / scale
    values = curve(grid)
    slopes = np.append(np.diff(values), 0.0)
    return values.astype(np.float32), slopes.astype(np.float32), np.float32(scale)


@dataclass(frozen=True)
class BitTable:
    """A curve tabulated on the float32 bit pattern of u = v + offset: cell u_bits >> shift, fraction
    u_bits & mask (in units of the cell's 2**shift steps; the slopes are per step)."""

    values: np.ndarray
    slopes: np.ndarray
    offset: np.float32
    shift: int
    mask: np.int32


def _bit_table(curve: Callable[[np.ndarray], np.ndarray], toe: float, bits: int = ENCODE_BITS) -> BitTable:
    """The BitTable of curve on v in [0, 1] (two cells past 1), the toe's end on a node.

    The arrays are indexed by the cell number itself (u_bits >> shift, about 2**18 for u near 1), so no
    subtraction; the cells below the offset are never read and stay zero pages of the allocation."""
    shift = 23 - bits
    want = toe + 2.0 ** -9
    octave = 2.0 ** np.floor(np.log2(want))
    node = octave * (1.0 + np.ceil((want / octave - 1.0) * 2 ** bits) / 2 ** bits)
    offset = np.float32(node - toe)
    first = int(offset.view(np.int32)) >> shift
    last = (int((np.float32(1.0) + offset).view(np.int32)) >> shift) + 2
    cells = np.arange(first, last + 1, dtype=np.int64)
    u = (cells << shift).astype(np.int32).view(np.float32).astype(np.float64)
    exact = curve(u - np.float64(offset))
    values = np.zeros(last + 1, np.float32)
    slopes = np.zeros(last + 1, np.float32)
    values[first:] = exact
    slopes[first:] = np.append(np.diff(exact), 0.0) / 2.0 ** shift
    mask = np.int32((1 << shift) - 1)
    for v, want in ((0.0, 0.0), (1.0, 1.0)):
        # the node value of the cells holding 0 and 1 set so that they come out exactly (a change within
        # float32 rounding: black stays 0 and an opaque alpha 1 through the table)
        bits = int((np.float32(v) + offset).view(np.int32))
        steps = np.float32(bits & int(mask))
        values[bits >> shift] = np.float32(want) - slopes[bits >> shift] * steps
    return BitTable(values, slopes, offset, shift, mask)


def _decode64(v: np.ndarray) -> np.ndarray:
    """The exact sRGB decode in float64."""
    return np.where(v <= colour.ENCODED_TOE, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _encode64(v: np.ndarray) -> np.ndarray:
    """The exact sRGB encode in float64."""
    return np.where(v <= colour.LINEAR_TOE, v * 12.92, 1.055 * np.maximum(v, 0.0) ** (1 / 2.4) - 0.055)


_DECODE = _table(_decode64, 8192, colour.ENCODED_TOE)
_ENCODE = _bit_table(_encode64, colour.LINEAR_TOE)


def _work(get, n: int) -> tuple:
    """This thread's float32 (t, g), int32 and intp work arrays of n values (views of one size for every
    block: fresh arrays cost page faults)."""
    size = max(n, BLOCK_VALUES)
    return (get("t", (size,))[:n], get("g", (size,))[:n], get("i32", (size,), np.int32)[:n],
            get("i", (size,), np.intp)[:n])


def _decode_cells(values: np.ndarray, get) -> tuple:
    """Cell index and fraction of each value on the decode table (uniform grid)."""
    t, g, i32, i = _work(get, values.size)
    np.multiply(values, _DECODE[2], out=t)
    np.floor(t, out=g)
    t -= g                                                  # the fraction of the cell
    np.copyto(i32, g, casting="unsafe")                     # float32 to int32 is one SIMD pass, to intp not
    np.copyto(i, i32)
    return _DECODE[0], _DECODE[1], i, t, g


def _encode_cells(values: np.ndarray, get) -> tuple:
    """Cell index and fraction (in steps) of each value on the encode BitTable."""
    t, g, i32, i = _work(get, values.size)
    np.add(values, _ENCODE.offset, out=t)
    bits = t.view(np.int32)
    np.right_shift(bits, _ENCODE.shift, out=i)
    np.bitwise_and(bits, _ENCODE.mask, out=i32)
    np.copyto(g, i32, casting="unsafe")
    return _ENCODE.values, _ENCODE.slopes, i, g, t


def _lookup(values: np.ndarray, decode: bool, get, lo: float, hi: float) -> None:
    """Transform a flat float32 array (its min lo and max hi) in place through a table; values outside
    [0, 1] exactly."""
    outside = None
    if lo < 0.0 or hi > 1.0:
        outside = (values < 0.0) | (values > 1.0)
        fixed = (colour.srgb_to_linear if decode else colour.linear_to_srgb)(values[outside])
    table, slopes, i, fraction, spare = (_decode_cells if decode else _encode_cells)(values, get)
    if outside is not None:
        np.clip(i, 0, table.size - 1, out=i)               # the indices of values in [0, 1] lie in the table
    base = values_of(table, i, values)
    slope = values_of(slopes, i, spare)
    slope *= fraction
    np.add(base, slope, out=values)
    if outside is not None:
        values[outside] = fixed


def _lookup_range(values: np.ndarray, decode: bool, get) -> None:
    """_lookup with the range measured."""
    _lookup(values, decode, get, float(values.min()), float(values.max()))


def transform_block(block: np.ndarray, decode: bool, premultiplied: bool = True,
                    scratch: Optional[Scratch] = None) -> None:
    """Decode (or encode) the colour of a C-contiguous float32 (..., C) block in place; alpha
    (the last of 2 or 4 channels) is kept, premultiplied colour divided by it and multiplied again.

    An opaque part (alpha all 1, every value in [0, 1]) is transformed whole and its alpha set to 1
    again, without keeping a copy."""
    c = block.shape[-1]
    flat = block.reshape(-1, c)
    get = (scratch or Scratch()).get
    alpha = c in (2, 4)
    rows = max(1, BLOCK_VALUES // c)
    for start in range(0, flat.shape[0], rows):
        part = flat[start:start + rows]
        values = part.reshape(-1)
        lo, hi = float(values.min()), float(values.max())
        if not alpha:
            _lookup(values, decode, get, lo, hi)
            continue
        lowest = float(part[:, c - 1].min())
        if lowest == 1.0 and hi <= 1.0:
            _lookup(values, decode, get, lo, hi)
            part[:, c - 1] = 1.0
            continue
        kept = get("kept", (rows,))[:part.shape[0]]
        kept[...] = part[:, c - 1]
        if premultiplied and lowest != 1.0:
            _straight(part, kept, lambda v: _lookup_range(v, decode, get), get)
        else:
            _lookup(values, decode, get, lo, hi)
        part[:, c - 1] = kept


def _straight(flat: np.ndarray, alpha: np.ndarray, transfer: Callable[[np.ndarray], None], get) -> None:
    """Apply transfer to the straight colour of premultiplied (P, C) pixels (alpha (P,)) in place.

    The factors are repeated over the channels: a (P, 1) operand broadcast over 4 channels runs
    numpy's inner loop 4 values at a time (see sample.bilinear)."""
    p, c = flat.shape
    inv = get("inv", (p,))
    inv.fill(0.0)
    np.divide(_f32(1.0), alpha, out=inv, where=alpha > 0)  # zero colour stays zero at alpha 0
    factor = get("factor", (p, c))
    for k in range(c):
        factor[:, k] = inv
    flat *= factor
    transfer(flat.reshape(-1))
    for k in range(c):
        factor[:, k] = alpha
    flat *= factor


def unit_opaque(image: np.ndarray) -> bool:
    """True if every value of an (H, W, C) float32 image lies in [0, 1] and its alpha (2 or 4 channels) is 1."""
    c = image.shape[-1]
    if c in (2, 4) and float(image[..., c - 1].min()) != 1.0:
        return False
    return float(image.min()) >= 0.0 and float(image.max()) <= 1.0


NEAR_UNIT_TOP = 1.0 + 2.0 ** -12
"""Largest value a near-unit block sends through the encode table unclamped (the table reaches two cells,
about 2**-10, past 1, and interpolates the exact curve there as closely as on [0, 1])."""


def block_encoder(scratch: Optional[Scratch] = None, unit: bool = False,
                  near_unit: bool = False) -> Callable[[np.ndarray], None]:
    """A function encoding one finished premultiplied block in place (what the warps call per block), in work
    arrays lent block by block and kept from frame to frame (Scratch.lease: every frame runs its blocks on a new
    pool of worker threads, and per-thread arrays made the encode on two threads cost 1.7x its time on one at
    512x512).

    unit: the caller knows every block to hold values in [0, 1] (or a float32 step above 1, still in the
    table) with alpha exactly 1, as a warp that only interpolates and mixes opaque images in [0, 1] makes
    them (see frames.unit_blocks); the blocks then go through the table whole, with no range or alpha
    check (0 and 1 come out exactly), the same values.

    near_unit: the blocks are opaque images in [0, 1] resampled through weights that sum to 1 only within
    float32 rounding (the mesh warp's area weights, supersampling; frames.near_unit_blocks): a part whose
    values lie in [0, NEAR_UNIT_TOP] goes through the table whole, any other is clamped into [0, 1] first,
    and alpha is set to exactly 1 after (the checked encoder would keep the rounding's 1 - 2**-24 and divide
    by it)."""
    stores = scratch or Scratch()
    top = _f32(NEAR_UNIT_TOP)

    def encode(block: np.ndarray) -> None:
        """Encode the block in place (unit, near_unit: its values through the table whole, part by part)."""
        with stores.lease() as store:
            if not (unit or near_unit):
                transform_block(block, False, True, store)
                return
            c = block.shape[-1]
            flat = block.reshape(-1, c)
            rows = max(1, BLOCK_VALUES // c)
            for start in range(0, flat.shape[0], rows):
                part = flat[start:start + rows]
                values = part.reshape(-1)
                if near_unit:
                    if not (float(values.min()) >= 0.0 and float(values.max()) <= top):
                        np.clip(values, _f32(0.0), _f32(1.0), out=values)
                _lookup(values, False, store.get, 0.0, 1.0)
                if near_unit and c in (2, 4):
                    part[:, c - 1] = 1.0
    return encode


def convert(image: np.ndarray, decode: bool, premultiplied: bool = True,
            rows: int = 32) -> np.ndarray:
    """A decoded (or encoded) float32 copy of an (H, W, C) image, in blocks of rows on the morph's
    threads."""
    out = np.array(image, np.float32, order="C")
    if out.ndim != 3:
        raise ValueError(f"an image must be (H, W, C) pixels, got shape {out.shape}")
    scratch = Scratch()
    with worker_pool() as pool:
        for_blocks(lambda r: transform_block(out[r:r + rows], decode, premultiplied, scratch),
                   range(0, out.shape[0], rows), pool)
    return out


def decode_image(image: np.ndarray, premultiplied: bool = False) -> np.ndarray:
    """core.common.colour.decode_image through the tables: an sRGB-encoded (H, W, C) image in
    linear light, float32, alpha unchanged."""
    return convert(image, True, premultiplied)


def encode_image(image: np.ndarray, premultiplied: bool = False) -> np.ndarray:
    """core.common.colour.encode_image through the tables: a linear-light (H, W, C) image
    sRGB-encoded, float32, alpha unchanged."""
    return convert(image, False, premultiplied)

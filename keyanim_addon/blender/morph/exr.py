"""Write RGBA half-float OpenEXR files straight from numpy (scanline, uncompressed), for Baked Frames and Baked Warps.

Blender's own Image.save() compresses (ZIP) and converts through an Image datablock; an uncompressed
half-float file is written here in one pass (a few ms at 1080p) and is what Blender's compositor reads fastest
(measured at 1080p: about 40 ms beyond a pass-through of an image in memory, against 110 ms for ZIP). The
values are stored as given (premultiplied linear light, as Blender writes renders), rounded to half floats
(relative error at most 2^-11).
"""
from __future__ import annotations

import os
import struct

import numpy as np

CHANNELS = "ABGR"
"""EXR lists channels in alphabetical order; the pixel data of a scanline follows that order."""


def _attribute(name: str, kind: str, value: bytes) -> bytes:
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value


def header(width: int, height: int, channels: tuple = tuple(CHANNELS)) -> bytes:
    """The magic number, version 2 (single-part scanline) and the required attributes; `channels` (half floats)
    in alphabetical order."""
    chlist = b"".join(c.encode() + b"\0" + struct.pack("<iB3xii", 1, 0, 1, 1) for c in channels) + b"\0"
    box = struct.pack("<iiii", 0, 0, width - 1, height - 1)
    attrs = [_attribute("channels", "chlist", chlist),
             _attribute("compression", "compression", b"\0"),
             _attribute("dataWindow", "box2i", box),
             _attribute("displayWindow", "box2i", box),
             _attribute("lineOrder", "lineOrder", b"\0"),
             _attribute("pixelAspectRatio", "float", struct.pack("<f", 1.0)),
             _attribute("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0)),
             _attribute("screenWindowWidth", "float", struct.pack("<f", 1.0))]
    return struct.pack("<ii", 20000630, 2) + b"".join(attrs) + b"\0"


def write_half_rgba(path: str, pixels: np.ndarray) -> int:
    """Write (H, W, 4) float pixels (top row first, RGBA) as an uncompressed half-float EXR; returns its bytes.

    The file is written under a temporary name and renamed, so a frame file is whole or absent."""
    return write_half_layers(path, {"": pixels})


def layer_channels(layer: str, passes: tuple) -> list[tuple[str, str, str]]:
    """(channel name, pass, component) of a multilayer file's RGBA passes, in the file's alphabetical order."""
    if not layer:
        return [(c, "", c) for c in CHANNELS]
    return sorted((f"{layer}.{p}.{c}", p, c) for p in passes for c in "RGBA")


def write_half_layers(path: str, passes: dict, layer: str = "") -> int:
    """Write RGBA passes {name: (H, W, 4) float pixels, top row first} as one uncompressed half-float EXR; returns
    its bytes. With a `layer` name the channels are "layer.pass.R" ..., which Blender reads as a multilayer image
    whose Image node has one RGBA output per pass (one file read for all); without, one pass named "" (RGBA).

    The file is written under a temporary name and renamed, so a frame file is whole or absent."""
    images = {name: np.asarray(p) for name, p in passes.items()}
    shapes = {p.shape for p in images.values()}
    if len(shapes) != 1 or len(next(iter(shapes))) != 3 or next(iter(shapes))[2] != 4:
        raise ValueError(f"write_half_layers needs (H, W, 4) pixels of one shape, got shapes {sorted(shapes)}")
    h, w, _ = next(iter(shapes))
    channels = layer_channels(layer, tuple(images))
    head = header(w, h, tuple(name for name, _, _ in channels))
    line_bytes = len(channels) * 2 * w
    block = np.dtype([("y", "<i4"), ("size", "<i4"), ("data", "<f2", (len(channels), w))])
    lines = np.empty(h, block)
    lines["y"] = np.arange(h, dtype=np.int32)
    lines["size"] = line_bytes
    for name, pixels in images.items():
        ks = [k for k, (_, p, _) in enumerate(channels) if p == name]
        cs = ["RGBA".index(channels[k][2]) for k in ks]
        lines["data"][:, ks[0]:ks[-1] + 1, :] = pixels[:, :, cs].astype(np.float16).transpose(0, 2, 1)
    first = len(head) + 8 * h
    offsets = first + np.arange(h, dtype=np.uint64) * np.uint64(block.itemsize)
    part = path + ".part"
    with open(part, "wb") as f:
        f.write(head)
        f.write(offsets.astype("<u8").tobytes())
        f.write(lines.tobytes())
    os.replace(part, path)
    return len(head) + 8 * h + lines.nbytes

"""Baked Frames: the core renders every frame of a morph into an EXR sequence; the compositor only reads it.

A render of the baked maps still warps two full images per frame in the compositor (Map UV, mixes, two map
files read); here the warp and the dissolve are the core's (morph_sequence, supersampling too) and Blender's
render reads one uncompressed half-float file per frame through an Image node. The values are what the
compositor works in: premultiplied linear light (8-bit sRGB images decoded as Blender decodes them), so the
render equals the core's frame within half-float rounding. The timing is baked in: the Warp and Dissolve
curves are applied when baking, not keyable afterwards. The saved .blend needs no KeyAnim to render.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Optional

import bpy
import numpy as np

from ...core.morph import frames as morph, light, sample
from .. import compat
from . import exr, nodes, staging

PREFIX = "frame_"


@dataclass
class BakeStats:
    """What a bake took: frames, seconds in the core's morph and in writing files, bytes per frame."""

    frames: int = 0
    core_seconds: float = 0.0
    write_seconds: float = 0.0
    bytes_per_frame: int = 0

    def timed(self, compute: Callable[[], Any], write: Callable[[Any], int]) -> None:
        """Count one frame: `compute()` timed as the core's work, `write(its result)` (returning the bytes
        written) as the files'."""
        started = time.perf_counter()
        value = compute()
        wrote = time.perf_counter()
        self.bytes_per_frame = write(value)
        self.core_seconds += wrote - started
        self.write_seconds += time.perf_counter() - wrote
        self.frames += 1

    def text(self) -> str:
        n = max(self.frames, 1)
        return (f"baked {self.frames} frames: core {self.core_seconds / n * 1e3:.0f} ms, files "
                f"{self.write_seconds / n * 1e3:.0f} ms per frame, {self.bytes_per_frame / 1e6:.1f} MB per frame")


def linear_pixels(image: bpy.types.Image) -> np.ndarray:
    """An image's pixels as the compositor reads them: (H, W, 4) float32, premultiplied linear light, top row
    first. 8-bit sRGB images are decoded (Blender hands their stored, straight values); float buffers are
    premultiplied linear already; 8-bit data (Non-Color) is read as it is. Other colour spaces: ValueError."""
    pixels = nodes.image_pixels(image)
    if image.is_float:
        return pixels
    settings = image.colorspace_settings
    if settings.is_data or settings.name == "Non-Color":
        return sample.premultiply(pixels)
    if settings.name != "sRGB":
        raise ValueError(f"Baked Frames reads 8-bit images in sRGB or Non-Color, and float images; "
                         f"{image.name!r} is in {settings.name!r}")
    return sample.premultiply(light.decode_image(pixels))


def frame_path(directory: str, frame: int) -> str:
    """The file of one morph frame (1-based)."""
    return os.path.join(directory, f"{PREFIX}{frame:04d}.exr")


def bake_frames(source: bpy.types.Image, target: bpy.types.Image, spec: morph.MorphSpec, frames: int,
                directory: str, progress: Optional[Callable[[int, int], None]] = None) -> tuple[str, BakeStats]:
    """Morph frames 1..frames with the core and write each as a half-float EXR; (first file, what it took). All
    or nothing (`staging.staged`): a bake that fails leaves the folder as it was."""
    s, t, _ = morph.match_images(linear_pixels(source), linear_pixels(target))
    h, w = s.shape[:2]
    spec.check(w, h)
    stats = BakeStats()
    sequence = morph.morph_sequence(s, t, spec, frames, out=np.empty(s.shape, np.float32))  # one frame array
    try:
        with staging.staged(directory) as folder:
            for i in range(frames):
                stats.timed(lambda: next(sequence),
                            lambda frame: exr.write_half_rgba(frame_path(folder, frame[0]), frame[1]))
                if progress:
                    progress(i + 1, frames)
    finally:
        sample.FRAME_ARRAYS.release()          # the core's kept frame arrays: Live Edit keeps them, a bake not
    return frame_path(directory, 1), stats


def frames_image(path: str) -> bpy.types.Image:
    """The baked sequence (first file `path`) as an Image datablock: linear, premultiplied."""
    img = bpy.data.images.load(path, check_existing=False)
    img.source = "SEQUENCE"
    img.alpha_mode = "PREMUL"
    return img


def add_frames_node(scene: bpy.types.Scene, path: str, frames: int, frame_start: int, name: str,
                    rows: int = 1) -> bpy.types.Node:
    """Put an Image node named `name` reading the baked sequence into the scene's compositor, wired to its output
    and the KeyAnim Viewer, in place of the nodes of an earlier morph of that name (or below the other nodes)."""
    fresh = compat.compositor_tree(scene, create=False) is None
    tree = compat.compositor_tree(scene)
    if fresh:
        tree.nodes.clear()                          # 4.x fills a new tree with Render Layers etc.
    old = [n for n in tree.nodes if n.name.startswith(name)]
    same = tree.nodes.get(name)
    origin = tuple(same.location) if same is not None else None
    for node in old:
        tree.nodes.remove(node)
    if origin is None:
        origin = nodes.free_origin(tree, rows)
    x0, y0 = origin
    node = nodes.image_node(tree, frames_image(path), name, (x0, y0), frames, frame_start)
    node.label = "Morph Frames"
    return nodes.finish_output(tree, node, (x0 + nodes.COLUMN_X[3], y0))

"""A compositor frame of a morph rendered and timed, for the morph benchmark (benchmarks/bench_morph.py)."""

from __future__ import annotations

import os
import tempfile
from typing import Callable

import bpy
import numpy as np

from ...core.morph import frames as morph
from .. import compat
from . import baked, field, nodes, warps


def _images(width: int, height: int, opaque: bool = False) -> list[bpy.types.Image]:
    """Two float images of random pixels (alpha 1 if opaque), the source and the target."""
    rng = np.random.default_rng(0)
    imgs = []
    for label in ("Source", "Target"):
        img = bpy.data.images.new(f"bench {label}", width, height, float_buffer=True)
        pixels = rng.random((width * height, 4)).astype(np.float32)
        if opaque:
            pixels[:, 3] = 1.0
        img.pixels.foreach_set(pixels.ravel())
        imgs.append(img)
    return imgs


def _renderer(scene: bpy.types.Scene) -> Callable[[], None]:
    """Render frame 2 of the scene once (a warm-up) and return a function rendering it again. The files the
    compositor reads per frame (map or frame sequences) are freed first, so each render reads them as a
    `blender -a` render of a new frame does (Blender would otherwise keep the decoded frame cached)."""
    tree = compat.compositor_tree(scene)
    sequences = [n.image for n in tree.nodes if n.bl_idname == "CompositorNodeImage" and n.image is not None
                 and n.image.source == "SEQUENCE"]

    def run() -> None:
        for image in sequences:
            image.buffers_free()
        with bpy.context.temp_override(scene=scene):
            bpy.ops.render.render(write_still=False)
    scene.frame_set(2)
    run()
    return run


def floor_call(width: int, height: int) -> Callable[[], None]:
    """Blender's own floor for a compositor frame: a render whose compositor passes one image through."""
    scene = bpy.data.scenes.new("KeyAnim Morph Bench Floor")
    tree = compat.compositor_tree(scene)
    tree.nodes.clear()
    node = tree.nodes.new("CompositorNodeImage")
    node.image = _images(width, height)[0]
    tree.links.new(compat.socket(node, "Image", out=True), compat.compositor_output_socket(tree))
    nodes.setup_render(scene, width, height, 1, 2)
    return _renderer(scene)


MODES = ("MAPS", "NODES", "FRAMES", "WARPS", "WARPS_OPAQUE")
"""How the bench scene's morph reaches the compositor: baked UV maps, the field in nodes (5.x), baked frames,
baked warps (the warped pair per frame, mixed in the compositor: random alpha, so alpha is mixed apart; of
opaque images, one Mix node)."""


def render_call(width: int, height: int, spec: morph.MorphSpec, mode: str = "MAPS") -> tuple[Callable[[], None], str]:
    """A function rendering one compositor frame of the spec's morph (frame 2 of 2, warmed up once), and a note
    on what the scene baked (Baked Frames: the core's and the file writes' ms per frame, MB per frame)."""
    scene, note = _morph_scene(width, height, spec, mode)
    return _renderer(scene), note


def _morph_scene(width: int, height: int, spec: morph.MorphSpec, mode: str) -> tuple[bpy.types.Scene, str]:
    """A scene whose compositor renders the spec's morph of two random images over 2 frames."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    scene = bpy.data.scenes.new("KeyAnim Morph Bench")
    tmp = tempfile.mkdtemp(prefix="keyanim_bench_")
    imgs = _images(width, height, opaque=mode == "WARPS_OPAQUE")
    group = None
    maps = None
    in_nodes = mode == "NODES"
    if mode == "FRAMES":
        path, stats = baked.bake_frames(imgs[0], imgs[1], spec, 2, tmp)
        baked.add_frames_node(scene, path, 2, 1, "KeyAnim Morph")
        nodes.setup_render(scene, width, height, 1, 2)
        return scene, stats.text()
    if mode in ("WARPS", "WARPS_OPAQUE"):
        path, stats, alpha = warps.bake_warps(imgs[0], imgs[1], spec, 2, tmp)
        node = warps.add_warps_nodes(scene, path, 2, 1, "KeyAnim Morph", spec.method, imgs[0], imgs[1], alpha)
        node.inputs["Dissolve"].default_value = 0.5
        nodes.setup_render(scene, width, height, 1, 2)
        return scene, stats.text()
    if in_nodes:
        group = field.build_group(len(spec.source), spec.border)
    elif spec.method != "DISSOLVE":
        maps = nodes.bake_maps(spec, width, height, 2, tmp)
    node = nodes.add_morph_nodes(scene, spec.method, imgs[0], imgs[1], maps, 2, 1, spec.border, group=group)
    if in_nodes:
        field.set_lines(node, spec.source, spec.target, height)
        node.inputs["Warp"].default_value = 0.5
    node.inputs["Dissolve"].default_value = 0.5
    nodes.setup_render(scene, width, height, 1, 2)
    scene.render.filepath = os.path.join(tmp, "out_")
    scene.render.image_settings.file_format = "OPEN_EXR"
    return scene, ""

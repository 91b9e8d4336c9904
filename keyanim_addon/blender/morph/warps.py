"""Baked Warps: the core warps both images to every frame's in-between shape; the compositor only mixes them.

Baked Frames bake the dissolve in too; baked maps leave the compositor two Map UV warps per frame. Here the core
(frames.warp_pair, the warp half of morph_frame) writes per frame the source and the target warped to that
frame's shape, premultiplied linear light as the compositor works (baked.linear_pixels), into ONE uncompressed
half-float multilayer EXR (layer "Warp", RGBA passes "Source" and "Target": the Image node has one output per
pass, so a frame is one file read). The group "KeyAnim Baked Warps" mixes them by its keyable Dissolve input: one
Mix node where both warped images are opaque (opaque images, clamped borders), else "KeyAnim Baked Warps (Alpha)"
mixes alpha apart too (the compositor's Mix keeps the first input's alpha), which costs about as much again on
4.3. So the warp timing is baked and the dissolve stays keyable, as with baked maps, and the render equals the
core's frame within half-float rounding. The saved .blend needs no KeyAnim to render.
"""
from __future__ import annotations

import os
from typing import Callable, Optional

import bpy
import numpy as np

from ...core.morph import frames as morph, sample
from .. import compat
from . import baked, exr, layout, nodes, staging
from .layout import IMAGE_NODE_HEIGHT

PREFIX = "warps_"
LAYER = "Warp"
PASSES = ("Source", "Target")
GROUP_NAME = "KeyAnim Baked Warps"
GROUP_PROPERTY = "keyanim_baked_warps"
"""On the group: "OPAQUE" or "ALPHA", marking it as a Baked Warps mix (its name may be taken by a user's group)."""
SOURCES_PROPERTY = ("keyanim_warp_source", "keyanim_warp_target")
"""On the morph node: the two images the warps were baked from (ID pointers, so they stay in the file), which
Live Edit morphs and re-bakes from."""


def frame_path(directory: str, frame: int) -> str:
    """The file of one morph frame's warped pair (1-based)."""
    return os.path.join(directory, f"{PREFIX}{frame:04d}.exr")


def warped(source, target, spec: morph.MorphSpec, w: float, out: Optional[tuple] = None) -> tuple:
    """The pair of one frame: both (linear, matched) images warped to the in-between shape at warp weight w, into
    `out` (two kept arrays, see frames.warp_pair) if given."""
    return morph.warp_pair(source, target, spec, w, out=out)


def write_pair(path: str, pair: tuple) -> int:
    """Write one frame's warped source and target into its multilayer file; its bytes."""
    return exr.write_half_layers(path, dict(zip(PASSES, pair)), LAYER)


def opaque(source: np.ndarray, target: np.ndarray, spec: morph.MorphSpec) -> bool:
    """Whether every warped image of the morph is opaque: both images' alpha exactly 1 and clamped borders (a
    warp then reads alpha 1 everywhere, within the mesh warp's rounding), so one Mix node mixes them."""
    return spec.border == "CLAMP" and bool(np.all(source[..., 3] == 1.0)) and bool(np.all(target[..., 3] == 1.0))


def bake_warps(source: bpy.types.Image, target: bpy.types.Image, spec: morph.MorphSpec, frames: int,
               directory: str, progress: Optional[Callable[[int, int], None]] = None
               ) -> tuple[str, baked.BakeStats, bool]:
    """Warp the images to the shape of every frame 1..frames with the core and write each pair; (first file,
    what it took, whether the warped images need their alpha mixed: not `opaque`). All or nothing
    (`staging.staged`): a bake that fails (a full disk) leaves the folder as it was."""
    s, t, _ = morph.match_images(baked.linear_pixels(source), baked.linear_pixels(target))
    h, w = s.shape[:2]
    spec.check(w, h)
    stats = baked.BakeStats()
    numbers, warps, _ = morph.sequence_weights(spec, frames)
    kept = (np.empty(s.shape, np.float32), np.empty(t.shape, np.float32))     # one pair of arrays for all frames
    try:
        with staging.staged(directory) as folder:
            for i, (n, weight) in enumerate(zip(numbers, warps)):
                stats.timed(lambda: warped(s, t, spec, float(weight), kept),
                            lambda pair: write_pair(frame_path(folder, int(n)), pair))
                if progress:
                    progress(i + 1, frames)
    finally:
        sample.FRAME_ARRAYS.release()          # the core's kept frame arrays: Live Edit keeps them, a bake not
    tidy(directory, (PREFIX,), frames)
    return frame_path(directory, 1), stats, not opaque(s, t, spec)


KEYANIM_PREFIXES = ("warps_", "frame_", "map_source_", "map_target_")
"""The numbered files KeyAnim's bakes write into a morph's folder (Baked Warps, Baked Frames, Baked Maps)."""


def tidy(directory: str, keep: tuple = (), frames: int = 0) -> list[str]:
    """Remove from a morph's folder the files of its other bakes (KEYANIM_PREFIXES not in `keep`) and those of
    `keep` numbered above `frames` (an earlier, longer bake): a re-run or a switch of mode leaves none behind.
    Only names of the form prefix + digits + ".exr" are touched. The paths removed."""
    gone = []
    if not os.path.isdir(directory):
        return gone
    for name in sorted(os.listdir(directory)):
        prefix = next((p for p in KEYANIM_PREFIXES if name.startswith(p)), None)
        stem = name[len(prefix):-len(".exr")] if prefix else ""
        if prefix is None or not name.endswith(".exr") or not stem.isdigit():
            continue
        if prefix not in keep or int(stem) > frames:
            os.remove(os.path.join(directory, name))
            gone.append(os.path.join(directory, name))
    return gone


def drop_unused_sequences(directory: str) -> list[str]:
    """Remove the image sequences of a morph's folder that no node uses any more (an earlier run's); their
    names. Blender would drop them only when the file is saved and opened again."""
    folder = os.path.normcase(os.path.abspath(directory))
    gone = []
    for image in list(bpy.data.images):
        if image.users == 0 and image.source == "SEQUENCE" and os.path.normcase(
                os.path.dirname(os.path.abspath(bpy.path.abspath(image.filepath)))) == folder:
            gone.append(image.name)
            bpy.data.images.remove(image)
    return gone


def find_group(alpha: bool = True) -> Optional[bpy.types.NodeTree]:
    """The Baked Warps group of this file that mixes alpha apart (or the opaque one), or None."""
    kind = "ALPHA" if alpha else "OPAQUE"
    return next((g for g in bpy.data.node_groups if g.get(GROUP_PROPERTY) == kind), None)


def build_group(alpha: bool = True) -> bpy.types.NodeTree:
    """Create or rebuild "KeyAnim Baked Warps (Alpha)" (or, for opaque warps, "KeyAnim Baked Warps"): inputs
    Source and Target (the warped pair), the keyable Dissolve; output their mix, in all four channels with alpha
    (nodes.mix_rgba: the compositor's Mix keeps the first input's alpha), by one Mix node without."""
    tree = find_group(alpha)
    if tree is None:
        tree = bpy.data.node_groups.new(GROUP_NAME + (" (Alpha)" if alpha else ""), "CompositorNodeTree")
    tree.nodes.clear()
    tree.interface.clear()
    tree[GROUP_PROPERTY] = "ALPHA" if alpha else "OPAQUE"
    tree[nodes.METHOD_PROPERTY] = "WARPS"            # a KeyAnim morph group (the Image Morph panel keys it)
    iface = tree.interface
    for label in PASSES:
        sock = iface.new_socket(label, in_out="INPUT", socket_type="NodeSocketColor")
        sock.description = f"The {label.lower()} image warped to the frame's in-between shape, baked by KeyAnim"
    fac = iface.new_socket("Dissolve", in_out="INPUT", socket_type="NodeSocketFloat")
    fac.min_value, fac.max_value, fac.default_value = 0.0, 1.0, 0.0
    fac.description = "Cross-dissolve weight: 0 shows the warped source, 1 the warped target"
    iface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    gin = tree.nodes.new("NodeGroupInput")
    gout = tree.nodes.new("NodeGroupOutput")
    factor, a, b = (compat.socket(gin, key, out=True) for key in ("Dissolve", "Source", "Target"))
    if alpha:
        result = nodes.mix_rgba(tree, factor, a, b, (400, 0))
    else:
        mix, f, ma, mb, result = nodes.mix_node(tree)
        for sock, value in ((f, factor), (ma, a), (mb, b)):
            tree.links.new(value, sock)
    tree.links.new(result, compat.socket(gout, "Image"))
    layout.tidy(tree)
    return tree


def warps_image(path: str) -> bpy.types.Image:
    """The baked sequence (first file `path`) as an Image datablock: multilayer, linear, premultiplied."""
    img = bpy.data.images.load(path, check_existing=False)
    img.source = "SEQUENCE"
    img.alpha_mode = "PREMUL"
    return img


def add_warps_nodes(scene: bpy.types.Scene, path: str, frames: int, frame_start: int, name: str, method: str,
                    source: bpy.types.Image, target: bpy.types.Image, alpha: bool = True,
                    dropped: Optional[list] = None) -> bpy.types.Node:
    """Put the Baked Warps block into the scene's compositor: one Image node reading the sequence, both of its
    outputs into the group node `name` (its group mixing alpha apart if `alpha`), wired to the output and the
    KeyAnim Viewer. A group node of that name from an earlier run stays in place (so the animation of its Dissolve
    stays; inputs the group lacks are backed up, removed and appended to `dropped`); the other nodes of that morph
    are replaced."""
    tree = nodes.morph_tree(scene)
    node = nodes.group_node(tree, name, find_group(alpha) or build_group(alpha), method, 1, dropped)
    node[SOURCES_PROPERTY[0]], node[SOURCES_PROPERTY[1]] = source, target
    x0, y0 = node.location
    image = nodes.image_node(tree, warps_image(path), f"{name} Warps",
                             (x0 + nodes.COLUMN_X[0], y0 + IMAGE_NODE_HEIGHT / 2), frames, frame_start)
    image.label = "Baked Warps"
    for label in PASSES:
        tree.links.new(compat.socket(image, label, out=True), compat.socket(node, label))
    return nodes.finish_output(tree, node, (x0 + nodes.COLUMN_X[3], y0))


def images_of(node: bpy.types.Node) -> tuple[bpy.types.Image, bpy.types.Image]:
    """The source and target images a Baked Warps node was baked from; ValueError if they are gone."""
    images = [node.get(key) for key in SOURCES_PROPERTY]
    if any(not isinstance(i, bpy.types.Image) for i in images):
        raise ValueError(f"{node.name} does not name the images its warps were baked from")
    return images[0], images[1]


def is_warps(node: bpy.types.Node) -> bool:
    """Whether a compositor node is a Baked Warps morph node."""
    return node.bl_idname == "CompositorNodeGroup" and node.node_tree is not None and \
        bool(node.node_tree.get(GROUP_PROPERTY))


def sequence_node(node: bpy.types.Node) -> bpy.types.Node:
    """The Image node feeding a Baked Warps node's Source input."""
    links = node.inputs["Source"].links
    if not links or getattr(links[0].from_node, "image", None) is None:
        raise ValueError(f"{node.name} has no Baked Warps image node")
    return links[0].from_node

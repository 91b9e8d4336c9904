"""Compositor node groups "KeyAnim Feature Morph", "KeyAnim Mesh Morph", "KeyAnim Cross Dissolve".

The cross-dissolve is computed in nodes (one Mix with a keyable Dissolve). On 5.x the feature morph
is computed in nodes too (nodes_morph_field: keyable Warp, lines as inputs). The mesh morph, and
the feature morph on 4.x, are baked: per frame the core computes where every output pixel reads
the source and the target image (the composed Smythe two-pass mapping, or the Beier-Neely field)
and writes it as a float32 EXR UV map (R = u, G = v, B = 1); the groups read the two map sequences
with Map UV nodes (bilinear on 5.x; on 4.x, whose Map UV only has nearest and EWA filtering, four
nearest taps mixed by the fractions computed in Math nodes) and mix the warped images by the
keyable Dissolve input. So the saved .blend renders on any Blender without KeyAnim or Python.
"""
from __future__ import annotations

import os
from typing import Callable, Optional, Sequence

import bpy
import numpy as np

from ...core.morph import frames as morph
from .. import compat
from . import layout, staging
from . import timing as morph_timing
from .layout import IMAGE_NODE_HEIGHT, node_height

GROUP_NAMES = {"FEATURE": "KeyAnim Feature Morph", "MESH": "KeyAnim Mesh Morph",
               "DISSOLVE": "KeyAnim Cross Dissolve"}
MAP_PREFIXES = ("map_source_", "map_target_")
METHOD_PROPERTY = "keyanim_morph_method"
MAP_LAYOUT_PROPERTY = "keyanim_map_layout"


def _new_node(tree: bpy.types.NodeTree, types: Sequence[str]) -> bpy.types.Node:
    """The first of `types` this Blender can add to a compositor tree (node sets differ by version: compat picks
    the order, so that no type this version refuses is tried, which would print an error)."""
    for bl_idname in compat.compositor_node_types(types):
        try:
            return tree.nodes.new(bl_idname)
        except RuntimeError:
            continue
    raise RuntimeError(f"none of the node types {types} exists in this Blender's compositor")


def mix_node(tree: bpy.types.NodeTree) -> tuple:
    """A colour Mix node: (node, factor, A, B, result) sockets (ShaderNodeMix or the 4.x MixRGB)."""
    node = _new_node(tree, ("ShaderNodeMix", "CompositorNodeMixRGB"))
    if node.bl_idname == "ShaderNodeMix":
        node.data_type = "RGBA"
        node.blend_type = "MIX"
        node.clamp_factor = True
        return (node, compat.socket(node, "Factor_Float"), compat.socket(node, "A_Color"),
                compat.socket(node, "B_Color"), compat.socket(node, "Result_Color", out=True))
    node.blend_type = "MIX"
    node.use_alpha = False
    return (node, compat.socket(node, "Fac"), compat.socket(node, "Image"), compat.socket(node, "Image_001"),
            compat.socket(node, "Image", out=True))


def mix_rgba(tree: bpy.types.NodeTree, factor, a, b, location=(0, 0)) -> bpy.types.NodeSocket:
    """a·(1 - f) + b·f in all four channels (the compositor's Mix keeps A's alpha, so alpha is
    mixed apart with Math nodes and put back with Set Alpha, Replace Alpha)."""
    x, y = location
    mix, f, ma, mb, color = mix_node(tree)
    mix.location = (x, y)
    for sock, value in ((f, factor), (ma, a), (mb, b)):
        tree.links.new(value, sock)
    alphas = []
    for k, image in enumerate((a, b)):
        sep = tree.nodes.new("CompositorNodeSeparateColor")
        sep.location = (x - 200, y - 150 - 60 * k)
        sep.hide = True
        tree.links.new(image, compat.socket(sep, "Image"))
        alphas.append(compat.socket(sep, "Alpha", out=True))
    diff = _math(tree, "SUBTRACT", alphas[1], alphas[0], (x, y - 150))
    alpha = _math(tree, "MULTIPLY_ADD", diff, factor, (x + 150, y - 150), alphas[0])
    node = tree.nodes.new("CompositorNodeSetAlpha")
    node.location = (x + 300, y)
    if "Type" in node.inputs:
        compat.socket(node, "Type").default_value = "Replace Alpha"
    else:
        node.mode = "REPLACE_ALPHA"
    tree.links.new(color, compat.socket(node, "Image"))
    tree.links.new(alpha, compat.socket(node, "Alpha"))
    return compat.socket(node, "Image", out=True)


def native_bilinear() -> bool:
    """True if Map UV can interpolate bilinearly (5.x); 4.x offers only nearest and EWA filtering."""
    return "filter_type" not in bpy.types.CompositorNodeMapUV.bl_rna.properties


def map_uv_node(tree: bpy.types.NodeTree, border: str) -> bpy.types.Node:
    """A Map UV node reading bilinearly (5.x) or the nearest pixel (4.x), extended or clear outside."""
    node = tree.nodes.new("CompositorNodeMapUV")
    if native_bilinear():
        compat.socket(node, "Interpolation").default_value = "Bilinear"
        for axis in ("Extension X", "Extension Y"):
            compat.socket(node, axis).default_value = "Extend" if border == "CLAMP" else "Clip"
    else:
        node.filter_type = "NEAREST"
    return node


def _math(tree: bpy.types.NodeTree, op: str, a, b, location, c=None) -> bpy.types.NodeSocket:
    """A compositor Math node (ShaderNodeMath on 5.x, CompositorNodeMath on 4.x); b, c: socket or number."""
    node = _new_node(tree, ("ShaderNodeMath", "CompositorNodeMath"))
    node.operation = op
    node.location = location
    for key, value in (("Value", a), ("Value_001", b), ("Value_002", c)):
        if isinstance(value, bpy.types.NodeSocket):
            tree.links.new(value, compat.socket(node, key))
        elif value is not None:
            compat.socket(node, key).default_value = value
    return compat.socket(node, "Value", out=True)


def _combine(tree: bpy.types.NodeTree, x, y, location) -> bpy.types.NodeSocket:
    """The UV vector (x, y, 1): Map UV multiplies by the third component."""
    node = _new_node(tree, ("ShaderNodeCombineXYZ", "CompositorNodeCombineXYZ"))
    node.location = location
    tree.links.new(x, compat.socket(node, "X"))
    tree.links.new(y, compat.socket(node, "Y"))
    compat.socket(node, "Z").default_value = 1.0
    return compat.socket(node, "Vector", out=True)


def _taps_1d(tree: bpy.types.NodeTree, coord, size, border: str, location) -> tuple:
    """From a UV coordinate: the UVs of the two pixel centres around it and the fraction between.

    p = coord·size - 1/2, i = floor(p) (at most size - 2 for CLAMP, so the far tap stays inside),
    t = p - i; the taps are (i + 1/4) / size and (i + 5/4) / size: a quarter pixel in, so that
    the nearest lookup picks pixel i and i + 1 whether it rounds u·size (4.3) or truncates it.
    """
    x, y = location
    p = _math(tree, "MULTIPLY_ADD", coord, size, (x, y), -0.5)
    i = _math(tree, "FLOOR", p, None, (x + 150, y))
    if border == "CLAMP":
        last = _math(tree, "SUBTRACT", size, 2.0, (x + 150, y - 120))
        i = _math(tree, "MINIMUM", i, last, (x + 300, y))
    t = _math(tree, "SUBTRACT", p, i, (x + 450, y))
    i1 = _math(tree, "ADD", i, 1.0, (x + 300, y - 240))
    taps = []
    for k, index in enumerate((i, i1)):
        offset = 0.25
        if border != "CLAMP":
            # a tap left of the image: a quarter pixel further out, so that a lookup that
            # truncates toward zero (4.4+) does not land on pixel 0
            offset = _math(tree, "SUBTRACT", 0.25, _math(tree, "LESS_THAN", index, 0.0, (x + 450, y - 360 - 120 * k)),
                           (x + 600, y - 360 - 120 * k))
        coord = _math(tree, "ADD", index, offset, (x + 450, y - 120 - 120 * k))
        taps.append(_math(tree, "DIVIDE", coord, size, (x + 600, y - 120 * k)))
    return taps[0], taps[1], t


def _bilinear_taps(tree: bpy.types.NodeTree, image, uv, width, height, border: str,
                   y0: float) -> bpy.types.NodeSocket:
    """Bilinear lookup from four nearest-pixel Map UV taps (4.x, whose Map UV has no bilinear)."""
    sep = _new_node(tree, ("CompositorNodeSeparateXYZ", "ShaderNodeSeparateXYZ"))
    sep.location = (-1700, y0)
    tree.links.new(uv, compat.socket(sep, "Vector"))
    u0, u1, tx = _taps_1d(tree, compat.socket(sep, "X", out=True), width, border, (-1500, y0 + 150))
    v0, v1, ty = _taps_1d(tree, compat.socket(sep, "Y", out=True), height, border, (-1500, y0 - 250))
    taps = []
    for k, (u, v) in enumerate(((u0, v0), (u1, v0), (u0, v1), (u1, v1))):
        node = map_uv_node(tree, border)
        node.location = (-450, y0 + 150 - 100 * k)
        tree.links.new(image, compat.socket(node, "Image"))
        tree.links.new(_combine(tree, u, v, (-650, y0 + 150 - 100 * k)), compat.socket(node, "UV"))
        taps.append(compat.socket(node, "Image", out=True))
    rows = [mix_rgba(tree, tx, left, right, (-250, y0 + 100 - 250 * k))
            for k, (left, right) in enumerate(((taps[0], taps[1]), (taps[2], taps[3])))]
    return mix_rgba(tree, ty, rows[0], rows[1], (100, y0))


def group_name(method: str, border: str = "CLAMP") -> str:
    """The group's name; transparent borders get their own group."""
    if method not in GROUP_NAMES:
        raise ValueError(f"method must be one of {tuple(GROUP_NAMES)}, got {method!r}")
    return GROUP_NAMES[method] + (" (Transparent)" if border == "TRANSPARENT" and method != "DISSOLVE" else "")


def find_group(method: str, border: str = "CLAMP") -> Optional[bpy.types.NodeTree]:
    """The map-reading (or dissolve) group of a method, or None. The node-computed feature group
    (nodes_morph_field) has the same name, made unique by Blender: it is not this one."""
    name = group_name(method, border)
    for tree in bpy.data.node_groups:
        suffix = tree.name[len(name):]
        if MAP_LAYOUT_PROPERTY in tree and tree.name.startswith(name) and (
                not suffix or (suffix[0] == "." and suffix[1:].isdigit())):
            return tree
    return None


def build_group(method: str, border: str = "CLAMP") -> bpy.types.NodeTree:
    """Create or rebuild the node group of a method (FEATURE, MESH or DISSOLVE)."""
    name = group_name(method, border)
    tree = find_group(method, border)
    if tree is None:
        tree = bpy.data.node_groups.new(name, "CompositorNodeTree")
    tree.nodes.clear()
    tree.interface.clear()
    tree[METHOD_PROPERTY] = method
    iface = tree.interface
    iface.new_socket("Source", in_out="INPUT", socket_type="NodeSocketColor")
    iface.new_socket("Target", in_out="INPUT", socket_type="NodeSocketColor")
    warp = method != "DISSOLVE"
    taps = warp and not native_bilinear()
    if warp:
        for label in ("Source Map", "Target Map"):
            sock = iface.new_socket(label, in_out="INPUT", socket_type="NodeSocketColor")
            sock.description = "Where each output pixel reads, baked by KeyAnim per frame"
    if taps:
        for label in ("Width", "Height"):
            sock = iface.new_socket(label, in_out="INPUT", socket_type="NodeSocketFloat")
            sock.description = f"Source image {label.lower()} in pixels (for the bilinear taps)"
    fac = iface.new_socket("Dissolve", in_out="INPUT", socket_type="NodeSocketFloat")
    fac.min_value, fac.max_value, fac.default_value = 0.0, 1.0, 0.0
    fac.description = "Cross-dissolve weight: 0 shows the warped source, 1 the warped target"
    iface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    tree[MAP_LAYOUT_PROPERTY] = "TAPS" if taps else "UV"
    gin = tree.nodes.new("NodeGroupInput")
    gout = tree.nodes.new("NodeGroupOutput")
    gin.location = (-1100, 0)
    sources = [compat.socket(gin, "Source", out=True), compat.socket(gin, "Target", out=True)]
    if taps:
        for k, (image, uv) in enumerate(zip(sources, ("Source Map", "Target Map"))):
            sources[k] = _bilinear_taps(tree, image, compat.socket(gin, uv, out=True),
                                        compat.socket(gin, "Width", out=True), compat.socket(gin, "Height", out=True),
                                        border, 400 - 800 * k)
    elif warp:
        for k, (image, uv) in enumerate(zip(sources, ("Source Map", "Target Map"))):
            node = map_uv_node(tree, border)
            node.name = node.label = f"Warp {image.name}"
            node.location = (-150, 150 - 300 * k)
            tree.links.new(image, compat.socket(node, "Image"))
            tree.links.new(compat.socket(gin, uv, out=True), compat.socket(node, "UV"))
            sources[k] = compat.socket(node, "Image", out=True)
    result = mix_rgba(tree, compat.socket(gin, "Dissolve", out=True), sources[0], sources[1], (400, 0))
    tree.links.new(result, compat.socket(gout, "Image"))
    layout.tidy(tree)
    return tree


def image_pixels(image: bpy.types.Image) -> np.ndarray:
    """An image's pixels as (H, W, 4) float32, top row first (Blender stores bottom-up)."""
    w, h = image.size
    if w == 0 or h == 0:
        raise ValueError(f"image {image.name!r} has no pixels (missing or unreadable file?)")
    buf = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(buf)
    return buf.reshape(h, w, 4)[::-1].copy()


def write_exr(path: str, pixels: np.ndarray) -> None:
    """Write (H, W, 4) float32 pixels (top row first) as a full-float EXR without colour transform."""
    h, w, _ = pixels.shape
    img = bpy.data.images.new("KeyAnim EXR", w, h, alpha=True, float_buffer=True, is_data=True)
    try:
        img.pixels.foreach_set(np.ascontiguousarray(pixels[::-1], np.float32).ravel())
        img.filepath_raw = path
        img.file_format = "OPEN_EXR"
        img.use_half_precision = False
        img.save()
    finally:
        bpy.data.images.remove(img)


def uv_map(sx: np.ndarray, sy: np.ndarray, border: str) -> np.ndarray:
    """Pixel positions → the map image the group reads: (u, v, 1, 1), top row first.

    Map UV multiplies its result by the third UV component (a render UV pass's coverage), so it
    is 1. CLAMP clamps the positions to the pixel centres, as the core's bilinear lookup does.
    """
    h, w = sx.shape
    if border == "CLAMP":
        sx = np.clip(sx, 0.5, w - 0.5)
        sy = np.clip(sy, 0.5, h - 0.5)
    out = np.ones((h, w, 4), np.float32)
    out[..., 0] = sx / np.float32(w)
    out[..., 1] = np.float32(1.0) - sy / np.float32(h)      # Blender's v is up
    return out


def map_paths(directory: str, frame: int) -> tuple[str, str]:
    """The source and target map files of one morph frame."""
    return tuple(os.path.join(directory, f"{p}{frame:04d}.exr") for p in MAP_PREFIXES)


def bake_maps(spec: morph.MorphSpec, width: int, height: int, frames: int, directory: str,
              progress: Optional[Callable[[int, int], None]] = None) -> list[str]:
    """Write the map pair of every frame 1..frames into `directory`; return the first pair. All or nothing
    (`staging.staged`): a bake that fails leaves the folder as it was."""
    spec.check(width, height)
    numbers, warps, _ = morph.sequence_weights(spec, frames)
    with staging.staged(directory) as folder:
        for i, (n, w) in enumerate(zip(numbers, warps)):
            s_xy, t_xy = morph.source_coords(spec, width, height, float(w))
            for path, (sx, sy) in zip(map_paths(folder, int(n)), (s_xy, t_xy)):
                write_exr(path, uv_map(sx, sy, spec.border))
            if progress:
                progress(i + 1, len(numbers))
    return list(map_paths(directory, 1))


def sequence_image(path: str, frames: int) -> bpy.types.Image:
    """Load a numbered EXR sequence (first file `path`) as non-colour data."""
    img = bpy.data.images.load(path, check_existing=False)
    img.source = "SEQUENCE"
    img.colorspace_settings.is_data = True
    img.alpha_mode = "CHANNEL_PACKED"
    return img


def image_node(tree: bpy.types.NodeTree, image: bpy.types.Image, name: str, location,
               frames: int = 0, frame_start: int = 1) -> bpy.types.Node:
    """An Image node showing `image` (a sequence of `frames` starting at frame_start if frames)."""
    node = tree.nodes.new("CompositorNodeImage")
    node.image = image
    node.name = node.label = name
    node.location = location
    node.width = IMAGE_NODE_WIDTH
    if frames:
        node.frame_duration = frames
        node.frame_start = frame_start
        node.frame_offset = 0
        node.use_auto_refresh = True
    return node


IMAGE_NODE_WIDTH = 280.0
"""Image nodes wide enough for their image's name ("astronaut.jpg" with its user count, "map_source_0001.exr") and
their Color Space and Alpha rows: at the default 140 they show one letter of it."""
GROUP_NODE_WIDTH = 260.0
"""The morph group node: its group's name ("KeyAnim Feature Morph") shows whole beside the browse and user buttons."""
COLUMN_X = (-600, -260, 0, 320)
"""The columns of a morph block, relative to its group node: images, a resize, the group, the outputs."""
BLOCK_CENTRE_X = -(COLUMN_X[0] + COLUMN_X[3] + 140) / 2.0
"""The group node's x that centres a block (images to outputs, 140 units wide) on x = 0."""
BLOCK_GAP = 160
"""Room between the block of one morph and the next."""
OUTPUT_TYPES = ("CompositorNodeComposite", "NodeGroupOutput", "CompositorNodeViewer")
VIEWER_NAME = "KeyAnim Viewer"


def short_label(method: str) -> str:
    """The morph group node's title: the group's name without "KeyAnim " (fits the default node width)."""
    return GROUP_NAMES[method].split(" ", 1)[1]


def free_origin(tree: bpy.types.NodeTree, rows: int = 2) -> tuple[float, float]:
    """Where the group node of a new morph goes (half-way down its column of `rows` image nodes): in an empty
    tree, the block around the origin, where a new editor's view looks; else below every other node (the shared
    outputs aside), so that a second morph's nodes never land on the first's."""
    others = [n for n in tree.nodes if n.bl_idname not in OUTPUT_TYPES and n.parent is None]
    if not others:
        return BLOCK_CENTRE_X, 0.0
    bottom = min(n.location.y - node_height(n) for n in others)
    return BLOCK_CENTRE_X, min(0.0, bottom - BLOCK_GAP) - rows * IMAGE_NODE_HEIGHT / 2.0


def viewer_node(tree: bpy.types.NodeTree) -> bpy.types.Node:
    """The compositor's KeyAnim Viewer node (made once), so the editor's backdrop shows the morph while scrubbing."""
    node = tree.nodes.get(VIEWER_NAME)
    if node is None or node.bl_idname != "CompositorNodeViewer":
        node = tree.nodes.new("CompositorNodeViewer")
        node.name = VIEWER_NAME
        node.label = "Viewer"
    return node


def morph_tree(scene: bpy.types.Scene) -> bpy.types.NodeTree:
    """The scene's compositor tree, made if there is none (and then emptied: 4.x fills a new tree with Render
    Layers etc.)."""
    fresh = compat.compositor_tree(scene, create=False) is None
    tree = compat.compositor_tree(scene)
    if fresh:
        tree.nodes.clear()
    return tree


def group_node(tree: bpy.types.NodeTree, name: str, group: bpy.types.NodeTree, method: str, rows: int,
               dropped: Optional[list]) -> bpy.types.Node:
    """The morph's group node `name` running `group`: an earlier run's kept in place (removing a node removes the
    animation of its inputs; each input followed by name, animated inputs the group lacks backed up, removed and
    appended to `dropped`), else a new one below the other nodes (`rows` image nodes high); the morph's other
    nodes (named `name` ...) removed."""
    node = tree.nodes.get(name)
    if node is not None and node.bl_idname != "CompositorNodeGroup":
        node = None
    for old in [n for n in tree.nodes if n.name.startswith(name) and n != node]:
        tree.nodes.remove(old)
    if node is None:
        origin = free_origin(tree, rows)
        node = tree.nodes.new("CompositorNodeGroup")
        node.node_tree = group
        node.location = origin
    else:
        before = morph_timing.input_paths(node)
        node.node_tree = group
        lost = morph_timing.follow(tree, node, before)
        if dropped is not None:
            dropped.extend(lost)
    node.name = name
    node.label = short_label(method)
    node.width = GROUP_NODE_WIDTH
    return node


def add_morph_nodes(scene: bpy.types.Scene, method: str, source: bpy.types.Image,
                    target: bpy.types.Image, maps: Optional[Sequence[str]], frames: int,
                    frame_start: int, border: str = "CLAMP", name: str = "KeyAnim Morph",
                    group: Optional[bpy.types.NodeTree] = None,
                    dropped: Optional[list] = None) -> bpy.types.Node:
    """Add image nodes and a morph group node to the scene's compositor, wired to its output and a Viewer, and
    make the group node active (the Image Morph panel shows the active morph).

    `group` defaults to the method's map-reading group; `maps` (None for a dissolve or a group
    that computes its warp) are the first files of the two baked map sequences. A group node of
    that name from an earlier run is kept in place, so the animation of its inputs stays (following each
    input by name if the group changed); animated inputs the new group lacks are backed up,
    removed and their names appended to `dropped`. A new morph's nodes go below the nodes already there.
    """
    tree = morph_tree(scene)
    if group is None:
        group = find_group(method, border) or build_group(method, border)
    node = group_node(tree, name, group, method, 2 + len(maps or ()), dropped)
    x0, y0 = node.location
    images_x, resize_x, _, out_x = (x0 + dx for dx in COLUMN_X)
    top = y0 + (2 + len(maps or ())) * IMAGE_NODE_HEIGHT / 2.0      # the group node half-way down its images
    src = image_node(tree, source, f"{name} Source", (images_x, top))
    tgt = image_node(tree, target, f"{name} Target", (images_x, top - IMAGE_NODE_HEIGHT))
    src.label, tgt.label = "Source", "Target"
    tree.links.new(compat.socket(src, "Image", out=True), compat.socket(node, "Source"))
    target_out = compat.socket(tgt, "Image", out=True)
    if tuple(target.size) != tuple(source.size):
        target_out = _to_render_size(tree, target_out, (resize_x, top - IMAGE_NODE_HEIGHT))
        target_out.node.name = f"{name} Resize"
        target_out.node.label = "Resize Target"
    tree.links.new(target_out, compat.socket(node, "Target"))
    for k, (label, path) in enumerate(zip(("Source Map", "Target Map"), maps or ())):
        img = sequence_image(path, frames)
        mnode = image_node(tree, img, f"{name} {label}", (images_x, top - (2 + k) * IMAGE_NODE_HEIGHT), frames,
                           frame_start)
        mnode.label = label
        tree.links.new(compat.socket(mnode, "Image", out=True), compat.socket(node, label))
    if "Width" in node.inputs:
        compat.socket(node, "Width").default_value = source.size[0]
        compat.socket(node, "Height").default_value = source.size[1]
    return finish_output(tree, node, (out_x, y0))


def finish_output(tree: bpy.types.NodeTree, node: bpy.types.Node, at: tuple[float, float]) -> bpy.types.Node:
    """Wire the morph node's Image to the compositor's output and the KeyAnim Viewer placed at `at`, drop unlinked
    Render Layers nodes and make the morph node the only selected, active one; the node."""
    result = compat.socket(node, "Image", out=True)
    output = compat.compositor_output_socket(tree)
    tree.links.new(result, output)
    viewer = viewer_node(tree)
    tree.links.new(result, compat.socket(viewer, "Image"))
    output.node.location = at
    viewer.location = (at[0], at[1] - 180)
    # a Render Layers node left without links (4.x puts one in every new tree) would make the
    # render draw the 3D scene first (needs a camera and a GPU headless) for nothing
    for unused in [n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers"
                   and not any(s.is_linked for s in n.outputs)]:
        tree.nodes.remove(unused)
    for other in tree.nodes:
        other.select = False
    node.select = True
    tree.nodes.active = node
    return node


def _to_render_size(tree: bpy.types.NodeTree, image, location) -> bpy.types.NodeSocket:
    """A Scale node stretching an image to the render size (the source's): a target of another size."""
    node = tree.nodes.new("CompositorNodeScale")
    node.location = location
    if "Type" in node.inputs:
        compat.socket(node, "Type").default_value = "Render Size"
        compat.socket(node, "Frame Type").default_value = "Stretch"
    else:
        node.space = "RENDER_SIZE"
        node.frame_method = "STRETCH"
    tree.links.new(image, compat.socket(node, "Image"))
    return compat.socket(node, "Image", out=True)


def setup_render(scene: bpy.types.Scene, width: int, height: int, frame_start: int,
                 frames: int) -> None:
    """Render settings that reproduce the images: their size, the frame range, Standard view,
    no dither noise on 8-bit output (so an 8-bit frame 1 is the source image byte for byte)."""
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.use_compositing = True
    r.dither_intensity = 0.0
    scene.frame_start = frame_start
    scene.frame_end = frame_start + frames - 1
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0



"""Live morph editing: while Live Edit is on, moving a rig's feature lines or grid points in the 3D View redraws a
preview of the morph at every step of the drag, and the compositor morph made from the rig follows once the drag
rests.

A morph group node made from a rig remembers it (`link`). During a drag the compositor is not re-run (a CPU
compositor frame takes seconds at 960x540): `refresh` computes the frame on screen with the numpy core
(`core.morph.frames.morph_frame`, the same maths the compositor reproduces) and writes it into one hidden float
image, `.KeyAnim Morph Preview`, shown in an Image Editor. When the rig has rested for `SETTLE_S` (and when Live
Edit ends) `update` writes the rig into the compositor as the operator does: a warp computed in nodes gets its line
inputs, a baked warp gets the frame's map pair (Baked Warps: its warped pair) recomputed and rewritten.

The handlers (depsgraph_update_post for the preview, render_init and save_pre to end the mode, a timer for the
settle) exist only between `start` and `stop`; none is persistent, so loading a file drops them, and saving or
rendering ends Live Edit first: no handler at playback or render time, and the file holds no preview image.
"""

from __future__ import annotations

import json
import time

import bpy
import numpy as np

from .. import compat
from ...core.morph import frames as morph
from . import baked, field, nodes, rig as morph_rig, warps

RIG_LINK = "keyanim_rig"          # on the group node: the rig object's name
SPEC_LINK = "keyanim_spec"        # on the group node: the morph JSON it was made with, without its lines
MAPS_LINK = "keyanim_maps"        # on a baked morph's group node: its map folder
_seen: dict[tuple[str, str], str] = {}
"""(scene, node) -> the rig geometry last written, so an unchanged rig costs one comparison."""


def link(scene: bpy.types.Scene, node: bpy.types.Node, rig: bpy.types.Object, spec: morph.MorphSpec,
         maps: str = "") -> None:
    """Remember on `node` (in `scene`'s compositor) the rig it was made from, its settings and (baked) its maps."""
    data = morph.spec_to_json(spec)
    node[RIG_LINK] = rig.name
    node[SPEC_LINK] = json.dumps({k: v for k, v in data.items() if k not in _GEOMETRY})
    node[MAPS_LINK] = maps
    _seen[(scene.name, node.name)] = _geometry(morph_rig.spec_json(rig))


_GEOMETRY = ("source_lines", "target_lines", "source_mesh", "target_mesh")


def _geometry(data: dict) -> str:
    return json.dumps([data.get(k) for k in _GEOMETRY])


def linked(scene: bpy.types.Scene) -> list[tuple[bpy.types.Node, bpy.types.Object]]:
    """The scene's compositor morph nodes that follow a rig still in the file, with their rigs."""
    tree = compat.compositor_tree(scene, create=False)
    if tree is None:
        return []
    found = []
    for node in tree.nodes:
        obj = bpy.data.objects.get(node.get(RIG_LINK, "")) if node.bl_idname == "CompositorNodeGroup" else None
        if obj is not None and morph_rig.RIG_PROPERTY in obj:
            found.append((node, obj))
    return found


def update(scene: bpy.types.Scene) -> list[str]:
    """Write every changed linked rig into its morph node; the names of the nodes written. A rig that does not
    make a valid morph right now (a line dragged off the image) is skipped until it does."""
    written = []
    for node, obj in linked(scene):
        try:
            data = morph_rig.spec_json(obj)
        except ValueError:
            continue
        key, geometry = (scene.name, node.name), _geometry(data)
        if _seen.get(key) == geometry:
            continue
        settings = morph_rig.rig_settings(obj)
        width, height = int(settings["width"]), int(settings["height"])
        spec = morph.parse_spec({**json.loads(node.get(SPEC_LINK, "{}")), **{k: data[k] for k in _GEOMETRY
                                                                              if k in data}})
        if node.node_tree is not None and node.node_tree.get(field.LINES_PROPERTY) is not None:
            if len(spec.source) != node.node_tree[field.LINES_PROPERTY]:
                continue  # another line count needs another group: Add Image Morph again
            field.set_lines(node, spec.source, spec.target, height)
        elif node.get(MAPS_LINK) and warps.is_warps(node):
            rebake_warps_frame(scene, node, spec)
        elif node.get(MAPS_LINK):
            rebake_frame(scene, node, spec, width, height)
        else:
            continue
        _seen[key] = geometry
        written.append(node.name)
    return written


def map_frame(scene: bpy.types.Scene, node: bpy.types.Node) -> tuple[bpy.types.Node, int, int]:
    """The image node of a baked morph node's sequence (Source Map, or Baked Warps), the morph frame (1..frames)
    the scene shows, and the morph's frame count."""
    if warps.is_warps(node):
        image_node = warps.sequence_node(node)
    else:
        links = node.inputs["Source Map"].links
        if not links:
            raise ValueError(f"{node.name} has no Source Map image node")
        image_node = links[0].from_node
    frames = int(image_node.frame_duration)
    return image_node, int(np.clip(scene.frame_current - image_node.frame_start + 1, 1, frames)), frames


def rebake_frame(scene: bpy.types.Scene, node: bpy.types.Node, spec: morph.MorphSpec, width: int,
                 height: int) -> int:
    """Recompute and rewrite the map pair of the morph frame on screen, and reload the map images; its number."""
    _, frame, frames = map_frame(scene, node)
    _, warps, _ = morph.sequence_weights(spec, frames, frame, frame)
    coords = morph.source_coords(spec, width, height, float(warps[0]))
    for path, (sx, sy) in zip(nodes.map_paths(node[MAPS_LINK], frame), coords):
        nodes.write_exr(path, nodes.uv_map(sx, sy, spec.border))
    for name in ("Source Map", "Target Map"):
        for each in node.inputs[name].links:
            if getattr(each.from_node, "image", None) is not None:
                each.from_node.image.reload()
    return frame


def rebake_warps_frame(scene: bpy.types.Scene, node: bpy.types.Node, spec: morph.MorphSpec) -> int:
    """Baked Warps: recompute and rewrite the warped pair of the morph frame on screen, and reload the sequence;
    its number."""
    image_node, frame, frames = map_frame(scene, node)
    _, warp, _ = morph.sequence_weights(spec, frames, frame, frame)
    s, t = source_pixels(node)
    warps.write_pair(warps.frame_path(node[MAPS_LINK], frame), warps.warped(s, t, spec, float(warp[0])))
    image_node.image.reload()
    return frame


def editing() -> bool:
    """Someone works in a window (not a background run), and nothing plays back or renders."""
    windows = getattr(bpy.context.window_manager, "windows", ())
    if bpy.app.background or not windows or bpy.app.is_job_running("RENDER"):
        return False
    return not any(w.screen is not None and w.screen.is_animation_playing for w in windows)


PREVIEW_IMAGE = ".KeyAnim Morph Preview"
"""The preview's image: one float image, reused by every update; the leading dot keeps it out of image pickers."""
SETTLE_S = 0.5
"""A rig unchanged this long after a preview update has been let go: the compositor is brought up to date."""
TICK_S = 0.25


class _Mode:
    """What Live Edit works on: the scene and morph node by name (datablocks may be freed under it), the
    images' pixels read once, and the state of the preview against the compositor."""

    def __init__(self, scene: bpy.types.Scene, node: bpy.types.Node):
        self.scene, self.node = scene.name, node.name
        self.pixels: tuple = ()       # (key of the image inputs, source, target) as the core morphs them
        self.shown = ""               # key of the frame in the preview image
        self.changed_at = 0.0         # time.monotonic() of the last preview write the compositor lacks
        self.stale = False


_mode: "_Mode | None" = None


def _spec(node: bpy.types.Node, data: dict) -> morph.MorphSpec:
    """The MorphSpec of `node` with a rig's current lines or mesh (`data`, the rig's morph JSON), the field
    parameters as the node's inputs hold them where it has any."""
    settings = json.loads(node.get(SPEC_LINK, "{}"))
    for key in ("a", "b", "p"):
        if key in node.inputs and key in settings:
            settings[key] = float(node.inputs[key].default_value)
    return morph.parse_spec({**settings, **{k: data[k] for k in _GEOMETRY if k in data}})


def input_image(node: bpy.types.Node, name: str) -> bpy.types.Image:
    """The image feeding input `name` of a morph node (through a Resize node too)."""
    socket = node.inputs[name]
    while socket.links:
        source = socket.links[0].from_node
        if getattr(source, "image", None) is not None:
            return source.image
        linked_inputs = [s for s in source.inputs if s.links]
        if not linked_inputs:
            break
        socket = linked_inputs[0]
    raise ValueError(f"{node.name}'s {name} input has no image node")


def source_pixels(node: bpy.types.Node) -> tuple[np.ndarray, np.ndarray]:
    """The morph's source and target pixels (top row first, linear light, the target at the source's size),
    read once per Live Edit (again when an image input changes)."""
    images = list(warps.images_of(node)) if warps.is_warps(node) else \
        [input_image(node, name) for name in ("Source", "Target")]
    key = tuple((img.name, tuple(img.size), img.is_float) for img in images)
    if _mode is not None and _mode.pixels and _mode.pixels[0] == key:
        return _mode.pixels[1], _mode.pixels[2]
    s, t, _ = morph.match_images(*(baked.linear_pixels(img) for img in images))
    if _mode is not None:
        _mode.pixels = (key, s, t)
    return s, t


def weights(scene: bpy.types.Scene, node: bpy.types.Node, spec: morph.MorphSpec) -> tuple[float, float]:
    """The warp and dissolve weights of the frame on screen, as the compositor uses them: the node's (animated)
    Warp and Dissolve inputs, for a baked warp the warp of the map frame shown."""
    if "Warp" in node.inputs:
        warp = float(node.inputs["Warp"].default_value)
    else:
        _, frame, frames = map_frame(scene, node)
        warp = float(spec.warp(morph.frame_times(np.array([frame]), frames))[0])
    dissolve = float(node.inputs["Dissolve"].default_value) if "Dissolve" in node.inputs else warp
    return float(np.clip(warp, 0.0, 1.0)), float(np.clip(dissolve, 0.0, 1.0))


def preview_frame(scene: bpy.types.Scene, node: bpy.types.Node,
                  data: "dict | None" = None) -> tuple[np.ndarray, str]:
    """The core's morph frame on screen for the node's rig as it is now (top row first, linear light), and the
    key of what it was made from (rig geometry, weights, frame), so an unchanged rig is not morphed again."""
    data = morph_rig.spec_json(bpy.data.objects[node[RIG_LINK]]) if data is None else data
    spec = _spec(node, data)
    w, d = weights(scene, node, spec)
    s, t = source_pixels(node)
    return morph.morph_frame(s, t, spec, w, d), _key(scene, data, w, d)


def _key(scene: bpy.types.Scene, data: dict, w: float, d: float) -> str:
    return json.dumps([_geometry(data), w, d, scene.frame_current])


def preview_image(width: int, height: int) -> bpy.types.Image:
    """The preview image at width x height (made, or remade at another size, only when needed)."""
    image = bpy.data.images.get(PREVIEW_IMAGE)
    if image is not None and tuple(image.size) != (width, height):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(PREVIEW_IMAGE, width, height, alpha=True, float_buffer=True)
    return image


def write_preview(pixels: np.ndarray) -> bpy.types.Image:
    """Write (H, W, 4) float32 pixels (top row first) into the preview image in one foreach_set; Blender then
    redraws the editors showing it."""
    h, w = pixels.shape[:2]
    image = preview_image(w, h)
    image.pixels.foreach_set(np.ascontiguousarray(pixels[::-1], np.float32).ravel())
    return image


def running() -> bool:
    """Whether Live Edit is on (its depsgraph handler registered)."""
    return _on_depsgraph in bpy.app.handlers.depsgraph_update_post


def live_node() -> "bpy.types.Node | None":
    """The morph node Live Edit previews, while it is on and the node still exists."""
    if _mode is None or not running():
        return None
    scene = bpy.data.scenes.get(_mode.scene)
    tree = compat.compositor_tree(scene, create=False) if scene is not None else None
    return tree.nodes.get(_mode.node) if tree is not None else None


def refresh() -> bool:
    """Bring the preview up to date with the rig (a drag step); whether it was written. A rig that does not
    make a valid morph right now (a line dragged onto its other end) keeps the last preview."""
    node = live_node()
    if node is None:
        return False
    try:
        scene = bpy.data.scenes[_mode.scene]
        data = morph_rig.spec_json(bpy.data.objects[node[RIG_LINK]])
        if _key(scene, data, *weights(scene, node, _spec(node, data))) == _mode.shown:
            return False
        pixels, key = preview_frame(scene, node, data)
    except (ValueError, KeyError):
        return False
    write_preview(pixels)
    _mode.shown, _mode.changed_at, _mode.stale = key, time.monotonic(), True
    return True


def settle(force: bool = False) -> list[str]:
    """Write the rig into the compositor once the preview has rested (or now, with force); the nodes written."""
    if _mode is None or not _mode.stale or not (force or time.monotonic() - _mode.changed_at >= SETTLE_S):
        return []
    scene = bpy.data.scenes.get(_mode.scene)
    _mode.stale = False
    return update(scene) if scene is not None else []


def show(context: bpy.types.Context, image: bpy.types.Image) -> str:
    """Show the preview in every unpinned Image Editor of the open windows, or in a new one beside the 3D View
    (its area split) if there is none; where it is shown, in words ("" without a window)."""
    shown = 0
    for window in getattr(context.window_manager, "windows", ()):
        for area in window.screen.areas if window.screen is not None else ():
            if area.type == "IMAGE_EDITOR" and not area.spaces.active.use_image_pin:
                area.spaces.active.image = image
                shown += 1
    if shown:
        return f"in the Image Editor{'s' if shown > 1 else ''}"
    window = context.window
    views = [a for a in (window.screen.areas if window is not None and window.screen else ()) if a.type == "VIEW_3D"]
    if not views:
        return ""
    area = max(views, key=lambda a: a.width * a.height)
    before = {a.as_pointer() for a in window.screen.areas}
    region = next(r for r in area.regions if r.type == "WINDOW")
    with context.temp_override(window=window, area=area, region=region):
        bpy.ops.screen.area_split(direction="VERTICAL", factor=0.5)
    new = [a for a in window.screen.areas if a.as_pointer() not in before]
    if not new:
        return ""
    new[0].type = "IMAGE_EDITOR"
    new[0].spaces.active.image = image
    return "in a new Image Editor beside the 3D View"


def start(scene: bpy.types.Scene, node: bpy.types.Node) -> bpy.types.Image:
    """Turn Live Edit on for a morph node made from a rig: write the preview of its frame now and register the
    handlers that follow the drag (stopping an earlier Live Edit first); the preview image."""
    if bpy.data.objects.get(node.get(RIG_LINK, "")) is None:
        raise ValueError(f"{node.name} was not made from a rig in this file: add it from a rig to edit it live")
    stop(sync=False)
    global _mode
    pixels, key = preview_frame(scene, node)
    image = write_preview(pixels)
    _mode = _Mode(scene, node)
    _mode.shown, _mode.changed_at, _mode.stale = key, time.monotonic(), True
    for name, function in HANDLERS:
        if function not in getattr(bpy.app.handlers, name):
            getattr(bpy.app.handlers, name).append(function)
    bpy.app.timers.register(_tick, first_interval=TICK_S, persistent=False)
    return image


def stop(sync: bool = True) -> list[str]:
    """Turn Live Edit off: the compositor brought up to date (with sync), every handler and the timer removed,
    the preview image deleted; the compositor nodes written."""
    global _mode
    written = settle(force=True) if sync and _mode is not None else []
    for name, function in HANDLERS:
        _unhook(getattr(bpy.app.handlers, name), function)
    if bpy.app.timers.is_registered(_tick):
        bpy.app.timers.unregister(_tick)
    image = bpy.data.images.get(PREVIEW_IMAGE)
    if image is not None:
        bpy.data.images.remove(image)
    _mode = None
    return written


def handlers() -> list[str]:
    """The names of the bpy.app.handlers lists holding a Live Edit handler, and "timer" while its timer runs
    (empty when Live Edit is off)."""
    found = [name for name, function in HANDLERS if function in getattr(bpy.app.handlers, name)]
    return found + (["timer"] if bpy.app.timers.is_registered(_tick) else [])


def _unhook(handlers: list, function) -> None:
    """Remove `function` from a handler list. Blender calls a list's handlers by index, so removing one while
    the list runs (a save or render ending Live Edit from its own handler) would skip the next: a handler that is
    not the last is removed by a timer right after instead (doing nothing until then, as the mode is off)."""
    while function in handlers:
        if handlers[-1] is function or function is _on_depsgraph:
            handlers.remove(function)
        else:
            bpy.app.timers.register(lambda: None if running() else _unhook(handlers, function),
                                    first_interval=0.0, persistent=False)
            return


def _on_depsgraph(_scene, _depsgraph) -> None:
    """depsgraph_update_post while Live Edit is on: after an edit in a window, redraw the preview."""
    if editing():
        refresh()


def _on_render(*_args) -> None:
    """render_init: a render ends Live Edit first (the compositor brought up to date before it renders)."""
    if _mode is not None:
        stop()


def _on_save(*_args) -> None:
    """save_pre: saving ends Live Edit, so the file holds the up-to-date compositor and no preview image."""
    if _mode is not None:
        stop()


HANDLERS = (("depsgraph_update_post", _on_depsgraph), ("render_init", _on_render), ("save_pre", _on_save))


def _tick() -> "float | None":
    """The timer while Live Edit is on: the compositor follows once a drag has rested; gone when the mode is."""
    if _mode is None or not running():
        return None
    if editing():
        settle()
    return TICK_S

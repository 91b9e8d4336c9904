"""Image morph operators: add a morph to the compositor, create/import/export morph rigs.

The maths (Beier-Neely field, Smythe two-pass mapping, kinegraph timing) is in core.morph; the
node groups, the baked UV maps and the rigs are written by keyanim_addon.blender.morph.nodes and
keyanim_addon.blender.morph.rig.
"""
from __future__ import annotations

import os
import tempfile

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from ..keyanim_addon.blender import compat, guard, kinegraph as kinegraph_stack
from ..keyanim_addon.blender.morph import live as morph_live
from ..keyanim_addon.blender.morph import (rig as morph_rig, timing as morph_timing, nodes as nodes_morph,
    field as nodes_morph_field, baked as morph_baked, warps as morph_warps)
from ..keyanim_addon.core.kinegraph import graphs as kinegraph
from ..keyanim_addon.core.morph import frames as morph, sample as morph_sample
from . import base

METHOD_ITEMS = [
    ("FEATURE", "Feature Morph", "Beier-Neely field morph from feature line pairs (a feature rig)"),
    ("MESH", "Mesh Morph", "Smythe two-pass mesh warp from a control grid (a mesh rig)"),
    ("DISSOLVE", "Cross Dissolve", "Cross-dissolve only, no warp"),
]
TIMING_ITEMS = [("SPEC", "From Rig", "The kinegraph stored in the rig or spec (linear if none)")] + [
    (k, k.replace("_", " ").title(), f"{k.replace('_', ' ').lower()} kinegraph")
    for k in kinegraph.KINDS if k != "SKETCHED"]
SHAPE_ITEMS = [(s, s.title(), f"{s.lower()} ease") for s in kinegraph.SHAPES if s != "DURATION"]
WARP_ITEMS = [("AUTO", "Auto", "Baked Warps: the fastest render that keeps Dissolve keyable"),
              ("WARPS", "Baked Warps", "Bake both images warped to every frame's shape (one EXR per frame); the "
               "compositor mixes them by the keyable Dissolve; the warp timing is baked in"),
              ("NODES", "Nodes", "Compute the Beier-Neely field in compositor nodes (5.0, 5.2; feature only): "
               "keyable Warp, Dissolve and line end points, no files, a slower render"),
              ("BAKED", "Baked Maps", "Bake two UV maps per frame that Map UV nodes read"),
              ("FRAMES", "Baked Frames", "Bake every morphed frame (the core's, as an EXR sequence) for an Image "
               "node to read: the fastest render; the timing is baked in, Warp and Dissolve are not keyable")]
BORDER_ITEMS = [("SPEC", "From Rig", "The rig's or spec's border mode (clamp if none)"),
                ("CLAMP", "Clamp", "Outside the image repeat its edge pixels"),
                ("TRANSPARENT", "Transparent", "Outside the image is transparent")]


def resolve_image(name_or_path: str, what: str) -> bpy.types.Image:
    """An image datablock by name, or loaded from a file path; ValueError if missing or unreadable."""
    if not name_or_path:
        raise ValueError(f"no {what} image given")
    img = bpy.data.images.get(name_or_path)
    if img is None:
        path = bpy.path.abspath(name_or_path)
        if not os.path.isfile(path):
            raise ValueError(f"{what} image {name_or_path!r} is neither an image in this file nor a file")
        guard.image_budget(f"the {what} image {os.path.basename(path)!r}", path, morph_sample.MAX_PIXELS)
        try:
            img = bpy.data.images.load(path, check_existing=True)
        except RuntimeError as exc:
            raise ValueError(f"cannot read the {what} image {path!r}: {exc}") from None
    w, h = img.size
    if w == 0 or h == 0:
        raise ValueError(f"the {what} image {img.name!r} has no pixels (file missing or unreadable)")
    if w * h > morph_sample.MAX_PIXELS:
        raise ValueError(f"the {what} image ({w}x{h}) is larger than the morph handles in memory")
    return img


def _kinegraph_json(kind: str, shape: str, fallback: dict) -> dict:
    """Timing from the operator (kind and shape) or the spec's own when kind is SPEC."""
    if kind == "SPEC":
        return fallback
    return {"kind": kind, "shape": shape}


def key_input(tree: bpy.types.NodeTree, node: bpy.types.Node, name: str, timing: morph.Kinegraph,
              frame_start: int, frames: int) -> bpy.types.FCurve:
    """Key a group node input from 0 to 1 over the frames and shape it with the kinegraph."""
    sock = node.inputs[name]
    path = sock.path_from_id("default_value")
    old = compat.find_fcurve(tree, path)
    if old is not None:
        morph_timing.drop(tree, old)                 # with its kinegraph stack: a fresh start
    end = frame_start + frames - 1
    fcurve = compat.ensure_fcurve(tree, path)
    fcurve.keyframe_points.insert(frame_start, 0.0)
    fcurve.keyframe_points.insert(end, 1.0)
    for point in fcurve.keyframe_points:
        point.interpolation = "LINEAR"
    if timing.kind != "LINEAR":
        opts = timing.options
        samples = opts.get("samples")
        recipe = {"kind": timing.kind, "shape": opts.get("shape", "QUADRATIC"), "slopes": "EXPLICIT",
                  "slope_start": float(opts.get("m", 0.0)), "slope_end": float(opts.get("n", 0.0)),
                  "tension": 0.0, "ease_in_frames": 0.0, "ease_out_frames": 0.0,
                  "jump_at": float(opts.get("jump_at", 0.5)), "tolerance": kinegraph.DEFAULT_TOL,
                  "frame_start": float(frame_start), "frame_end": float(end), "mute": False,
                  "sketch": list(zip(*samples)) if samples else []}
        action = tree.animation_data.action
        slot = compat.fcurve_slot_identifiers(action).get(fcurve.as_pointer(), "")
        kinegraph_stack.apply(action, slot, fcurve, [recipe])
    return fcurve


def outside_lines(spec: morph.MorphSpec, width: int, height: int) -> list[int]:
    """The 1-based numbers of a feature morph's line pairs with an end off the width x height source image."""
    if spec.method != "FEATURE":
        return []
    ends = np.concatenate([np.asarray(spec.source, float), np.asarray(spec.target, float)], axis=1).reshape(-1, 4, 2)
    off = (ends[..., 0] < 0) | (ends[..., 0] > width) | (ends[..., 1] < 0) | (ends[..., 1] > height)
    return [int(i) + 1 for i in np.nonzero(off.any(axis=1))[0]]


def changed_render_note(scene: bpy.types.Scene, before: tuple) -> str:
    """What a morph changed in the scene's frame range and render size (before: start, end, x, y, percentage),
    as a report's tail ("" if nothing): the user should not find a new end frame unannounced."""
    start, end, x, y, percent = before
    r = scene.render
    note = ""
    if (start, end) != (scene.frame_start, scene.frame_end):
        note += f"; scene frames {start}-{end} → {scene.frame_start}-{scene.frame_end}"
    if (x, y, percent) != (r.resolution_x, r.resolution_y, r.resolution_percentage):
        note += f"; render size {x}x{y} {percent}% → {r.resolution_x}x{r.resolution_y} {r.resolution_percentage}%"
    return note


def name_of(spec: morph.MorphSpec) -> str:
    """The morph's node name in the compositor ("KeyAnim Feature Morph", ...)."""
    return f"KeyAnim {nodes_morph.GROUP_NAMES[spec.method].split(' ', 1)[1]}"


class _ImagePairDialog:
    """Mixin of the morph operators that open as a dialog whose first rows are Method, Source and Target."""

    def invoke(self, context: bpy.types.Context, event) -> set[str]:
        return context.window_manager.invoke_props_dialog(self)

    def draw_images(self) -> bpy.types.UILayout:
        """Draw Method, Source and Target (images picked from this file); returns the layout for the rest."""
        layout = self.layout
        layout.prop(self, "method")
        layout.prop_search(self, "source_image", bpy.data, "images")
        layout.prop_search(self, "target_image", bpy.data, "images")
        return layout


class KEYANIM_OT_add_image_morph(_ImagePairDialog, bpy.types.Operator):
    """Add a KeyAnim image morph (feature, mesh or cross-dissolve) to the scene's compositor"""

    bl_idname = "keyanim.add_image_morph"
    bl_label = "KeyAnim Image Morph"
    bl_options = {"REGISTER", "UNDO"}

    method: EnumProperty(name="Method", items=METHOD_ITEMS, default="FEATURE")
    source_image: StringProperty(name="Source", description="Source image: datablock name or file path")
    target_image: StringProperty(name="Target", description="Target image: datablock name or file path")
    rig: StringProperty(name="Rig", description="Feature or mesh rig object holding the correspondences")
    spec_path: StringProperty(name="Spec", description="Morph JSON file instead of a rig", subtype="FILE_PATH")
    frames: IntProperty(name="Frames", description="Length of the morph: frame 1 source, last target",
                        default=48, soft_min=2, soft_max=1000)
    frame_start: IntProperty(name="Start Frame", description="Scene frame of the source image", default=1)
    map_directory: StringProperty(name="Map Folder", subtype="DIR_PATH",
                                  description="Where the baked UV maps go (default: //keyanim_morph/)")
    warp_kind: EnumProperty(name="Warp Timing", items=TIMING_ITEMS, default="SPEC")
    warp_shape: EnumProperty(name="Warp Shape", items=SHAPE_ITEMS, default="QUADRATIC")
    dissolve_kind: EnumProperty(name="Dissolve Timing", items=TIMING_ITEMS, default="SPEC")
    dissolve_shape: EnumProperty(name="Dissolve Shape", items=SHAPE_ITEMS, default="QUADRATIC")
    border: EnumProperty(name="Border", items=BORDER_ITEMS, default="SPEC")
    warp_mode: EnumProperty(name="Warp Mode", items=WARP_ITEMS, default="AUTO",
                            description="How the warp reaches the compositor (Auto = Baked Warps)")
    keep_timing: BoolProperty(name="Keep Edited Timing", default=True,
                              description="On a re-run keep Warp and Dissolve keys edited or re-timed since "
                                          "KeyAnim wrote them (off: re-key them, the old keys are backed up "
                                          "for Restore Morph Timing)")

    def time_input(self, tree: bpy.types.NodeTree, node: bpy.types.Node, name: str,
                   timing: morph.Kinegraph, done: dict) -> None:
        """Key one input from 0 to 1, unless it holds an animation that is not KeyAnim's own."""
        fcurve = morph_timing.find(tree, node, name)
        if fcurve is not None and (len(fcurve.keyframe_points) or len(fcurve.modifiers)) \
                and not morph_timing.written_by_keyanim(node, name, fcurve):
            if self.keep_timing:
                done["kept"].append(name)
                return
            morph_timing.back_up(tree, fcurve)
            done["backed up"].append(name)
        if fcurve is not None:
            morph_timing.drop(tree, fcurve)
        fcurve = key_input(tree, node, name, timing, self.frame_start, self.frames)
        morph_timing.remember(node, name, fcurve)

    def spec_data(self) -> dict:
        """The morph JSON from the rig or the spec file (nothing for a dissolve)."""
        if self.method == "DISSOLVE":
            data = {"method": "dissolve"}
            if self.spec_path:
                data.update({k: v for k, v in morph_rig.read_json(bpy.path.abspath(self.spec_path)).items()
                             if k in ("warp", "dissolve", "border")})
            return data
        if self.spec_path:
            data = morph_rig.read_json(bpy.path.abspath(self.spec_path))
        elif self.rig:
            obj = bpy.data.objects.get(self.rig)
            if obj is None:
                raise ValueError(f"no object named {self.rig!r}")
            data = morph_rig.spec_json(obj)
        else:
            raise ValueError(f"a {self.method.lower()} morph needs a rig object or a spec file")
        if str(data.get("method", "")).upper() != self.method:
            raise ValueError(f"the rig/spec holds a {data.get('method')!r} morph, not {self.method.lower()}")
        return data

    def directory(self, name: str) -> str:
        """The folder for the baked maps."""
        if self.map_directory:
            return bpy.path.abspath(self.map_directory)
        if bpy.data.filepath:
            return bpy.path.abspath(f"//keyanim_morph/{bpy.path.clean_name(name)}")
        return os.path.join(tempfile.gettempdir(), "keyanim_morph", bpy.path.clean_name(name))

    @guard.atomic
    def execute(self, context: bpy.types.Context) -> set[str]:
        scene = context.scene
        guard.finite_props(self, "frames", lo=2, hi=guard.FRAME_BUDGET)
        guard.finite_props(self, "frame_start", lo=0, hi=guard.MAX_FRAME - self.frames + 1)
        try:
            source = resolve_image(self.source_image, "source")
            target = resolve_image(self.target_image, "target")
            data = dict(self.spec_data())
            data["warp"] = _kinegraph_json(self.warp_kind, self.warp_shape, data.get("warp"))
            data["dissolve"] = _kinegraph_json(self.dissolve_kind, self.dissolve_shape, data.get("dissolve"))
            if self.border != "SPEC":
                data["border"] = self.border
            spec = morph.parse_spec(data)
            width, height = source.size
            spec.check(width, height)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        mode = self.mode()
        if mode == "FRAMES":
            return self.bake_frames(context, source, target, spec, name_of(spec))
        if mode == "NODES" and spec.method == "MESH":
            self.report({"ERROR"}, "a mesh morph's warp cannot be computed in nodes: use Baked Warps, Baked Maps or "
                                   "Baked Frames")
            return {"CANCELLED"}
        in_nodes = mode == "NODES"
        if in_nodes and not nodes_morph_field.available():
            self.report({"ERROR"}, "this Blender's compositor cannot compute the warp in nodes: use Baked Warps")
            return {"CANCELLED"}
        if spec.supersample != 1 and mode != "WARPS":
            base.report(self, context, "supersample applies to the command line, Baked Warps and Baked Frames only: "
                                     "the compositor's other groups sample once per pixel", "WARNING")
        name = name_of(spec)
        maps = None
        done = {"kept": [], "backed up": [], "dropped": []}
        baked_note = ""
        if mode == "WARPS":
            try:
                with base.progress(context, self.frames) as step:
                    path, stats, alpha = morph_warps.bake_warps(source, target, spec, self.frames,
                                                                self.directory(name), lambda i, n: step(i))
            except OSError as exc:
                self.report({"ERROR"}, f"cannot write the warped images: {exc}")
                return {"CANCELLED"}
            node = morph_warps.add_warps_nodes(scene, path, self.frames, self.frame_start, name, spec.method,
                                               source, target, alpha, done["dropped"])
            baked_note = f"; {stats.text()} into {os.path.dirname(path)}"
        elif in_nodes:
            group = nodes_morph_field.find_group(len(spec.source), spec.border) or \
                nodes_morph_field.build_group(len(spec.source), spec.border)
            node = nodes_morph.add_morph_nodes(scene, spec.method, source, target, None, self.frames,
                                               self.frame_start, spec.border, name, group, done["dropped"])
            nodes_morph_field.set_lines(node, spec.source, spec.target, height)
            for key, value in (("a", spec.params.a), ("b", spec.params.b), ("p", spec.params.p)):
                node.inputs[key].default_value = value
            self.time_input(compat.compositor_tree(scene), node, "Warp", spec.warp, done)
        elif spec.method != "DISSOLVE":
            try:
                with base.progress(context, self.frames) as step:
                    maps = nodes_morph.bake_maps(spec, width, height, self.frames, self.directory(name),
                                                 lambda i, n: step(i))
            except (OSError, RuntimeError) as exc:
                self.report({"ERROR"}, f"cannot write the UV maps: {exc}")
                return {"CANCELLED"}
        if not in_nodes and mode != "WARPS":
            node = nodes_morph.add_morph_nodes(scene, spec.method, source, target, maps, self.frames,
                                               self.frame_start, spec.border, name, None, done["dropped"])
        self.time_input(compat.compositor_tree(scene), node, "Dissolve", spec.dissolve, done)
        if mode != "DISSOLVE":
            self.tidy(name, mode)
        if self.rig and not self.spec_path and spec.method != "DISSOLVE":  # the backdrop follows the rig's edits
            morph_live.link(scene, node, bpy.data.objects[self.rig], spec, "" if in_nodes else self.directory(name))
        before = (scene.frame_start, scene.frame_end, scene.render.resolution_x, scene.render.resolution_y,
                  scene.render.resolution_percentage)
        nodes_morph.setup_render(scene, width, height, self.frame_start, self.frames)
        note = changed_render_note(scene, before)
        if tuple(target.size) != tuple(source.size):
            note = f"; target {target.size[0]}x{target.size[1]} resampled to the source's {width}x{height}"
        outside = outside_lines(spec, width, height)
        if outside:
            base.report(self, context, f"line(s) {', '.join(map(str, outside))} reach outside the {width}x{height} "
                                     f"source image: line coordinates are the source's pixels (y down), for the "
                                     f"target lines too", "WARNING")
        if done["kept"]:
            note += (f"; kept your keys on {', '.join(done['kept'])} (Keep Edited Timing off re-keys "
                     f"them)")
        if done["backed up"]:
            note += (f"; re-keyed {', '.join(done['backed up'])}, your keys are backed up "
                     f"(Restore Morph Timing puts them back)")
        if done["dropped"]:
            note += (f"; the new group has no {', '.join(done['dropped'])} input: its keys are backed "
                     f"up and removed")
        base.report(self, context, f"{name}: {self.frames} frames from {self.frame_start}{baked_note}{note}",
                  "WARNING" if done["backed up"] or done["dropped"] else "INFO")
        return {"FINISHED"}

    def tidy(self, name: str, mode: str) -> None:
        """Leave in the morph's folder only the files its nodes now read (a re-run or a switch of mode removes the
        others), and in the file no image sequence of that folder that nothing uses."""
        directory = self.directory(name)
        keep = {"WARPS": (morph_warps.PREFIX,), "FRAMES": (morph_baked.PREFIX,),
                "BAKED": nodes_morph.MAP_PREFIXES}.get(mode, ())
        morph_warps.tidy(directory, keep, self.frames)
        morph_warps.drop_unused_sequences(directory)

    def mode(self) -> str:
        """The warp mode this run uses: DISSOLVE for a cross-dissolve, Baked Warps for Auto, else the one chosen."""
        if self.method == "DISSOLVE":
            return "DISSOLVE"
        return "WARPS" if self.warp_mode == "AUTO" else self.warp_mode

    def bake_frames(self, context: bpy.types.Context, source: bpy.types.Image, target: bpy.types.Image,
                    spec: morph.MorphSpec, name: str) -> set[str]:
        """Baked Frames: the core morphs every frame into the map folder; an Image node reads the sequence."""
        scene = context.scene
        try:
            with base.progress(context, self.frames) as step:
                path, stats = morph_baked.bake_frames(source, target, spec, self.frames, self.directory(name),
                                                      lambda i, n: step(i))
        except OSError as exc:
            self.report({"ERROR"}, f"cannot write the frames: {exc}")
            return {"CANCELLED"}
        tree = compat.compositor_tree(scene, create=False)
        old = tree.nodes.get(name) if tree is not None else None
        if old is not None and old.bl_idname == "CompositorNodeGroup":   # its own keys go; the user's stay
            for input_name in morph_timing.INPUTS:
                fcurve = morph_timing.find(tree, old, input_name)
                if fcurve is not None and morph_timing.written_by_keyanim(old, input_name, fcurve):
                    morph_timing.drop(tree, fcurve)
        morph_baked.add_frames_node(scene, path, self.frames, self.frame_start, name)
        self.tidy(name, "FRAMES")
        width, height = source.size
        before = (scene.frame_start, scene.frame_end, scene.render.resolution_x, scene.render.resolution_y,
                  scene.render.resolution_percentage)
        nodes_morph.setup_render(scene, width, height, self.frame_start, self.frames)
        note = changed_render_note(scene, before)
        if tuple(target.size) != tuple(source.size):
            note += f"; target {target.size[0]}x{target.size[1]} resampled to the source's {width}x{height}"
        base.report(self, context, f"{name}: {stats.text()} into {os.path.dirname(path)}; {self.frames} frames "
                                   f"from {self.frame_start}{note}")
        return {"FINISHED"}

    def bakes_maps(self) -> bool:
        """Whether this run writes files (Baked Warps, Baked Maps, Baked Frames; not a warp in nodes or a
        cross-dissolve)."""
        return self.method != "DISSOLVE" and self.warp_mode != "NODES"

    def draw(self, context: bpy.types.Context) -> None:
        """Only what applies to the method: no rig, warp, border or map folder for a cross-dissolve, no map folder
        for a warp computed in nodes; a missing image is flagged before OK (which then refuses)."""
        layout = self.draw_images()
        if not (self.source_image and self.target_image):
            row = layout.row()
            row.alert = True
            row.label(text="Pick a Source and a Target image", icon="ERROR")
        if self.method != "DISSOLVE":
            layout.prop_search(self, "rig", bpy.data, "objects")
            layout.prop(self, "spec_path")
            layout.prop(self, "warp_kind", text="Warp")
        layout.prop(self, "dissolve_kind", text="Dissolve")
        layout.prop(self, "frames")
        layout.prop(self, "frame_start")
        if self.method != "DISSOLVE":
            layout.prop(self, "warp_mode")
        if self.bakes_maps():
            layout.prop(self, "map_directory")
        if self.method != "DISSOLVE":
            layout.prop(self, "border")
        layout.prop(self, "keep_timing")


class KEYANIM_OT_restore_morph_timing(bpy.types.Operator):
    """Put back the Warp and Dissolve keys that a re-run of KeyAnim Image Morph replaced"""

    bl_idname = "keyanim.restore_morph_timing"
    bl_label = "Restore Morph Timing"
    bl_options = {"REGISTER", "UNDO"}

    node: StringProperty(name="Node", description="Morph group node in the scene's compositor "
                                                  "(default: the active node)")

    def execute(self, context: bpy.types.Context) -> set[str]:
        tree = compat.compositor_tree(context.scene, create=False)
        node = None
        if tree is not None:
            node = tree.nodes.get(self.node) if self.node else tree.nodes.active
        if node is None or node.bl_idname != "CompositorNodeGroup":
            self.report({"ERROR"}, f"no morph group node {self.node!r} in the scene's compositor")
            return {"CANCELLED"}
        if not any(morph_timing.has_backup(tree, node, name) for name in morph_timing.INPUTS):
            self.report({"ERROR"}, f"{node.name} has no backed-up Warp or Dissolve keys")
            return {"CANCELLED"}
        restored = [name for name in morph_timing.INPUTS if morph_timing.restore(tree, node, name)]
        base.report(self, context, f"{node.name}: restored the keys of {', '.join(restored)}")
        return {"FINISHED"}


class KEYANIM_OT_add_morph_rig(_ImagePairDialog, bpy.types.Operator):
    """Add a morph rig (feature lines or control grid) over planes showing the two images"""

    bl_idname = "keyanim.add_morph_rig"
    bl_label = "KeyAnim Morph Rig"
    bl_options = {"REGISTER", "UNDO"}

    method: EnumProperty(name="Method", items=METHOD_ITEMS[:2], default="FEATURE")
    source_image: StringProperty(name="Source", description="Source image: datablock name or file path")
    target_image: StringProperty(name="Target", description="Target image: datablock name or file path")
    rows: IntProperty(name="Rows", description="Control grid rows", default=5, soft_min=2, soft_max=64)
    cols: IntProperty(name="Columns", description="Control grid columns", default=5, soft_min=2, soft_max=64)
    spec_path: StringProperty(name="Import", description="Morph JSON to import (else a default rig)",
                              subtype="FILE_PATH")
    name: StringProperty(name="Name", default="KeyAnim Morph Rig")

    @guard.atomic
    def execute(self, context: bpy.types.Context) -> set[str]:
        guard.finite_props(self, "rows", "cols", lo=2, hi=1000)
        try:
            source = resolve_image(self.source_image, "source")
            target = resolve_image(self.target_image, "target")
            width, height = source.size
            if self.spec_path:
                data = morph_rig.read_json(bpy.path.abspath(self.spec_path))
            else:
                data = morph_rig.default_spec(self.method, width, height, self.rows, self.cols)
            spec = morph.parse_spec(data)
            if spec.method == "DISSOLVE":
                raise ValueError("the spec is a cross-dissolve: it has no correspondences for a rig")
            spec.check(width, height)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        coll = context.scene.collection
        morph_rig.image_plane(source, f"{self.name} Source Plane", -0.002, coll)
        back = morph_rig.image_plane(target, f"{self.name} Target Plane", -0.004, coll)
        if context.view_layer and back.name in context.view_layer.objects:
            back.hide_set(True)
        obj = morph_rig.create_rig(data, width, height, self.name, coll, (source.name, target.name))
        if context.view_layer:
            context.view_layer.objects.active = obj
        base.report(self, context, f"{obj.name}: edit the Source and Target shape keys")
        return {"FINISHED"}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.draw_images()
        if self.method == "MESH":
            layout.prop(self, "rows")
            layout.prop(self, "cols")
        layout.prop(self, "spec_path")


class KEYANIM_OT_export_morph_rig(bpy.types.Operator):
    """Write a morph rig's correspondences as the morph JSON of scripts/morph.py"""

    bl_idname = "keyanim.export_morph_rig"
    bl_label = "KeyAnim Morph Spec (.json)"
    bl_options = {"REGISTER"}

    object: StringProperty(name="Rig", description="The rig object (default: the active object)")
    filepath: StringProperty(name="File", subtype="FILE_PATH")

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = base.object_or_active(context, self.object)
        if isinstance(obj, str):
            self.report({"ERROR"}, obj)
            return {"CANCELLED"}
        try:
            if not self.filepath:
                raise ValueError("no file given")
            data = morph_rig.export_json(obj, bpy.path.abspath(self.filepath))
        except (ValueError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        count = len(data.get("source_lines", data.get("source_mesh", [])))
        base.report(self, context, f"wrote {data['method']} spec ({count} lines/rows) to {self.filepath}")
        return {"FINISHED"}

    def invoke(self, context: bpy.types.Context, event) -> set[str]:
        self.filepath = "morph.json"
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


CLASSES = (KEYANIM_OT_add_image_morph, KEYANIM_OT_restore_morph_timing, KEYANIM_OT_add_morph_rig,
           KEYANIM_OT_export_morph_rig)


register, unregister = bpy.utils.register_classes_factory(CLASSES)

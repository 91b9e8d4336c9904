"""keyanim.apply_kinegraph / keyanim.remove_kinegraph: kinegraphs on the selected key segments, or on an
explicit target (ID name, data path, index, frame range) for scripts; Key menu entries in the Graph
Editor and Dope Sheet."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any, Optional

import bpy
import numpy as np
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy.types import Operator, PropertyGroup

from ..keyanim_addon.blender import compat, guard, keys
from ..keyanim_addon.blender import kinegraph as kstack
from ..keyanim_addon.core.kinegraph import graphs as kinegraph
from . import base

ID_TYPES = {
    "OBJECT": ("objects", None), "MATERIAL": ("materials", None), "MATERIAL_NODES": ("materials", "node_tree"),
    "NODETREE": ("node_groups", None), "SHAPE_KEY": ("shape_keys", None), "WORLD": ("worlds", None),
    "SCENE": ("scenes", None), "MESH": ("meshes", None), "CAMERA": ("cameras", None), "LIGHT": ("lights", None),
}
ID_ITEMS = [(k, k.replace("_", " ").title(), f"bpy.data.{v[0]}" + (f"[...].{v[1]}" if v[1] else ""))
            for k, v in ID_TYPES.items()]
NUMERIC = {"FloatProperty", "IntProperty"}
WHOLE = kstack.WHOLE_RANGE
FLOAT32_MAX = float(np.finfo(np.float32).max)


class KeyAnimSketchSample(PropertyGroup):
    """One (T, α) sample of a sketched kinegraph passed to the operator."""

    t: FloatProperty(name="T")
    a: FloatProperty(name="Alpha")


@dataclass
class Target:
    """One F-curve to change and the frame ranges (runs of segments) to change on it."""

    action: bpy.types.Action
    slot: str
    fcurve: bpy.types.FCurve
    ranges: list[tuple[float, float]]
    owner: Optional[bpy.types.ID] = None
    """The animated ID when the target names it or an active or selected object plays it (else found through the
    action's users: Blender's cache of a slot's users on 4.4+, a scan of the file on 4.3)."""


def resolve_id(id_type: str, name: str) -> bpy.types.ID:
    """The ID given by type and name; ValueError if there is none."""
    collection, attr = ID_TYPES[id_type]
    ids = getattr(bpy.data, collection)
    found = ids.get((name, None))  # a local ID: Blender compares names in C, twice as fast as get(name) ...
    if found is None:
        found = ids.get(name)      # ... which also finds a linked one (refused later, its library named)
    if found is not None and attr:
        found = getattr(found, attr)
    if found is None:
        raise ValueError(f"no {id_type.lower().replace('_', ' ')} named {name!r}")
    return found


def _property_type(id_data: bpy.types.ID, data_path: str) -> Optional[str]:
    """RNA type name of the animated property (FloatProperty, BoolProperty, ...), None if it does not resolve."""
    try:
        prop = id_data.path_resolve(data_path, False)
    except ValueError:
        return None
    return getattr(getattr(prop, "rna_type", None), "__name__", None)


def check_fcurve(fcurve: bpy.types.FCurve, owners: list[bpy.types.ID]) -> None:
    """ValueError if kinegraphs cannot act on this F-curve (locked, modifiers, non-numeric, too few keys)."""
    name = f"{fcurve.data_path}[{fcurve.array_index}]"
    if fcurve.lock:
        raise ValueError(f"F-curve {name} is locked")
    if len(fcurve.modifiers):
        raise ValueError(f"F-curve {name} has F-modifiers: remove them first, the keys would not play as the kinegraph")
    for owner in owners[:1]:
        kind = _property_type(owner, fcurve.data_path)
        if kind is None:
            raise ValueError(f"F-curve {name} does not resolve on {owner.name!r}")
        if kind not in NUMERIC:
            label = {"BoolProperty": "boolean"}.get(kind, kind.replace("Property", "").lower())
            article = "an" if label[:1] in "aeiou" else "a"
            raise ValueError(f"F-curve {name} animates {article} {label} property: "
                             "kinegraphs need a numeric one")
    n = len(fcurve.keyframe_points)
    if n < 2:
        raise ValueError(f"F-curve {name} has {'no keys' if n == 0 else 'only one key'}: a kinegraph needs 2")


def _runs(masks: list[np.ndarray], frames: list[np.ndarray]) -> list[list[tuple[float, float]]]:
    """Per F-curve, the frame ranges of the contiguous runs of True segments (masks padded with one False,
    so that the F-curves can be handled in one pass)."""
    mask = np.concatenate(masks).astype(np.int8)
    f = np.concatenate(frames).tolist()
    edges = np.diff(np.concatenate([[0], mask, [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    curve = np.searchsorted(np.cumsum([len(m) for m in masks]), starts, side="right")
    runs: list[list[tuple[float, float]]] = [[] for _ in masks]
    for c, a, b in zip(curve.tolist(), starts.tolist(), ends.tolist()):
        runs[c].append((f[a], f[b]))
    return runs


def explicit_targets(id_type: str, name: str, data_path: str, index: int, frame_start: float,
                     frame_end: float) -> list[Target]:
    """F-curves of an explicit target; ValueError with the reason if there are none."""
    id_data = resolve_id(id_type, name)
    bag, slot = compat.slot_fcurves(id_data)  # the F-curves are that slot's: no walk over the action's other slots
    if index >= 0:
        found = bag.find(data_path, index=index) if bag else None  # Blender's search: no walk over the F-curves
        curves = [found] if found is not None else []
    else:
        curves = [fc for fc in bag if fc.data_path == data_path]
    if not curves:
        raise ValueError(f"{id_data.name!r} has no F-curve {data_path}" + (f"[{index}]" if index >= 0 else ""))
    if not frame_end > frame_start:
        raise ValueError(f"frame_end ({frame_end:g}) must be after frame_start ({frame_start:g})")
    return [Target(id_data.animation_data.action, slot, fc, [(frame_start, frame_end)], id_data) for fc in curves]


def context_players(context: bpy.types.Context,
                    wanted: Optional[set[int]] = None) -> dict[int, tuple[bpy.types.ID, str]]:
    """F-curve pointer -> (object, slot identifier) for the F-curves that the active and the selected objects play
    (the ones an animation editor shows by default): a target among them gets its owner and slot from here, in
    time that grows with the selection, not with the action's slots or the file (`slot_users` walks every object
    on 4.3, `fcurve_slot_identifiers` every slot of the action). With `wanted` (F-curve pointers), the selected
    objects are read only if the active object does not play them all: Blender builds `selected_objects` by a walk
    over the view layer's objects (0.07 ms at 10,000)."""
    found: dict[int, tuple[bpy.types.ID, str]] = {}

    def add(obj: Optional[bpy.types.Object]) -> None:
        if obj is not None:
            curves, slot = compat.slot_fcurves(obj)
            for fc in curves:
                found.setdefault(fc.as_pointer(), (obj, slot))

    add(getattr(context, "active_object", None))
    if wanted is not None and wanted <= found.keys():
        return found
    for obj in getattr(context, "selected_objects", None) or ():
        add(obj)
    return found


def selected_targets(context: bpy.types.Context) -> list[Target]:
    """F-curves with selected key segments in the Graph Editor / Dope Sheet, one range per run of segments."""
    curves = getattr(context, "editable_fcurves", None)
    if curves is None:
        raise ValueError("no animation editor here: run from the Graph Editor or Dope Sheet, or give object "
                         "and data_path")
    found, masks, frames, slot_maps = [], [], [], {}
    for fc in curves:
        points = fc.keyframe_points
        n = len(points)
        if n < 2 or not isinstance(fc.id_data, bpy.types.Action):  # drivers and NLA control curves: not ours
            continue
        sel = np.zeros(n, dtype=bool)
        points.foreach_get("select_control_point", sel)
        pairs = sel[:-1] & sel[1:]
        if not pairs.any():
            continue
        co = np.empty(2 * n, dtype=np.float32)
        points.foreach_get("co", co)
        found.append(fc)
        masks.append(np.append(pairs, False))
        frames.append(co[0::2])
    targets = []
    players = context_players(context, {fc.as_pointer() for fc in found}) if found else {}
    for fc, runs in zip(found, _runs(masks, frames) if found else []):
        action = fc.id_data
        player = players.get(fc.as_pointer())
        if player is not None:
            targets.append(Target(action, player[1], fc, runs, player[0]))
            continue
        if action.name not in slot_maps:  # an F-curve of no selected object: walk its action's slots
            slot_maps[action.name] = compat.fcurve_slot_identifiers(action)
        targets.append(Target(action, slot_maps[action.name].get(fc.as_pointer(), ""), fc, runs))
    if not targets:
        raise ValueError("no key segment selected: select at least two neighbouring keys of an F-curve")
    return targets


@dataclass
class Planned:
    """What applying a kinegraph to one Target writes: its new recipes, the composed keys, its stack (or None)
    and, on the first kinegraph of the F-curve, the original keys to back up."""

    recipes: list[dict[str, Any]]
    composed: keys.KeyData
    stack: Any
    original: Optional[keys.KeyData]


FEW = 16
"""Up to this many targets on one action, each stack is found by Blender's own name search (in C); beyond, through
one dictionary of the action's stacks (a Python walk over all of them, which a call on one F-curve should not pay
in an action that holds many)."""


class Stacks:
    """The kinegraph stacks of the targets' F-curves, by action and stack name."""

    def __init__(self, targets: list[Target]) -> None:
        self.counts = Counter(target.action.as_pointer() for target in targets)
        self.maps: dict[int, dict[str, Any]] = {}

    def get(self, action: bpy.types.Action, key: str) -> Any:
        """The stack named `key` on `action`, or None."""
        ptr = action.as_pointer()
        if self.counts[ptr] <= FEW:
            return action.keyanim_kinegraphs.get(key)
        if ptr not in self.maps:
            self.maps[ptr] = {stack.name: stack for stack in action.keyanim_kinegraphs}
        return self.maps[ptr].get(key)


def plan(targets: list[Target], recipe: dict[str, Any]) -> list[Planned]:
    """Per target what to write, composed for all targets at once; ValueError on any failure, no writes."""
    stacks_of = Stacks(targets)
    users: dict[tuple[int, str], list[bpy.types.ID]] = {}
    news, originals, recipe_lists, stacks, backups = [], [], [], [], []
    for target in targets:
        fc = target.fcurve
        slot = (target.action.as_pointer(), target.slot)
        if target.owner is not None:
            users[slot] = [target.owner]
        elif slot not in users:
            users[slot] = compat.slot_users(target.action, target.slot)
        check_fcurve(fc, users[slot])
        key = kstack.stack_key(target.slot, fc.data_path, fc.array_index)
        stack = stacks_of.get(target.action, key)
        if kstack.edited(fc, stack):
            raise ValueError(f"F-curve {fc.data_path}[{fc.array_index}]: {kstack.EDITED}")
        stored = kstack.original_keys(target.action, key, raw=True)
        original = stored if stored else keys.read_keys_raw(fc)
        new = []
        for lo, hi in target.ranges:
            if not kstack.segments_in(original.frames, lo, hi).any():
                raise ValueError(f"F-curve {fc.data_path}[{fc.array_index}] has no key "
                                 f"segment inside frames {lo:g}..{hi:g}")
            new.append({**recipe, "frame_start": lo, "frame_end": hi})
        news.append(new)
        originals.append(original)
        recipe_lists.append(([kstack.recipe_of(layer) for layer in stack.layers] if stack else []) + new)
        stacks.append(stack)
        backups.append(None if stored else original)
    composed = kstack.compose_many(originals, recipe_lists)
    return [Planned(*row) for row in zip(news, composed, stacks, backups)]


class _Target:
    """Explicit-target properties shared by both operators."""

    object: StringProperty(name="ID Name", description="Name of the animated ID (empty: the selected keys)")
    id_type: EnumProperty(name="ID Type", items=ID_ITEMS, default="OBJECT")
    data_path: StringProperty(name="Data Path", description="Animated property, e.g. location or "
                              "pose.bones[\"Arm\"].rotation_euler")
    index: IntProperty(name="Index", description="Array index, -1 = every channel", default=-1, min=-1)
    frame_start: FloatProperty(name="Frame Start", default=-WHOLE)
    frame_end: FloatProperty(name="Frame End", default=WHOLE)

    def targets(self, context: bpy.types.Context) -> list[Target]:
        if self.object:
            if not self.data_path:
                raise ValueError("give data_path with object")
            return explicit_targets(self.id_type, self.object, self.data_path, self.index, self.frame_start,
                                    self.frame_end)
        return selected_targets(context)


def shortest_segment(targets: list[Target]) -> float:
    """The shortest key segment (in frames) inside the targets' frame ranges."""
    shortest = np.inf
    for target in targets:
        points = target.fcurve.keyframe_points
        co = np.empty(2 * len(points), dtype=np.float64)
        points.foreach_get("co", co)
        frames = co[0::2]
        for lo, hi in target.ranges:
            inside = kstack.segments_in(frames, lo, hi)
            if inside.any():
                shortest = min(shortest, float(np.diff(frames)[inside].min()))
    if not np.isfinite(shortest):
        raise ValueError("no key segment inside the frame range")
    return shortest


def draw_kind_fields(layout: bpy.types.UILayout, data: Any, panel: bool = False) -> None:
    """The fields `data.kind` uses (ease shape and lengths, slopes or tension, jump point), for the Kinegraph panel
    and the apply operator's redo panel; `panel` adds the preview length and shows both ease lengths."""
    kind = data.kind
    if kind in kinegraph.EASES:
        layout.prop(data, "shape")
        if data.shape == "DURATION":
            if panel or kind != "EASE_OUT":
                layout.prop(data, "ease_in_frames", text="Ease In")      # frames: the field shows the number
            if panel or kind != "EASE_IN":
                layout.prop(data, "ease_out_frames", text="Ease Out")
            if panel:
                layout.prop(data, "preview_frames", text="Preview")
    elif kind == "SPLINE":
        layout.prop(data, "slopes")
        if data.slopes == "EXPLICIT":
            layout.prop(data, "slope_start")
            layout.prop(data, "slope_end")
        else:
            layout.prop(data, "tension")
    elif kind == "JUMP":
        layout.prop(data, "jump_at")


class KEYANIM_OT_apply_kinegraph(_Target, Operator):
    """Apply a kinegraph to the selected key segments (or an explicit target), as native keys"""

    bl_idname = "keyanim.apply_kinegraph"
    bl_label = "Apply Kinegraph"
    bl_options = {"REGISTER", "UNDO"}

    kind: EnumProperty(name="Kind", items=kstack.KIND_ITEMS, default="EASE_IN_OUT")
    shape: EnumProperty(name="Shape", items=kstack.SHAPE_ITEMS, default="QUADRATIC")
    slopes: EnumProperty(name="Slopes", items=kstack.SLOPE_ITEMS, default="EXPLICIT")
    slope_start: FloatProperty(name="Start Slope", description="m = dα/dT at the start key", default=0.0)
    slope_end: FloatProperty(name="End Slope", description="n = dα/dT at the end key", default=0.0)
    tension: FloatProperty(name="Tension", default=0.0, soft_min=-1.0, soft_max=1.0)
    ease_in_frames: FloatProperty(name="Ease In Frames", default=0.0, soft_min=0.0,
                                  description="Shape Durations: frames of acceleration (not given: a third of the "
                                  "shortest segment)")
    ease_out_frames: FloatProperty(name="Ease Out Frames", default=0.0, soft_min=0.0,
                                   description="Shape Durations: frames of deceleration (not given: a third of the "
                                   "shortest segment)")
    jump_at: FloatProperty(name="Jump At", default=0.5, soft_min=0.0, soft_max=1.0)
    tolerance: FloatProperty(name="Tolerance", default=1e-4, min=1e-7, max=0.1, precision=6)
    sketch: CollectionProperty(type=KeyAnimSketchSample, options={"SKIP_SAVE"})

    def choose_durations(self, targets: list[Target]) -> None:
        """Shape Durations without ease frames: a third of the shortest selected segment each (0/0 would be a
        straight line with extra keys); ease frames with another shape: ValueError (they would be ignored). A
        redo keeps the frames of the run it repeats whatever shape the redo panel picks (they are hidden then)."""
        given = [name for name in ("ease_in_frames", "ease_out_frames") if self.properties.is_property_set(name)]
        if self.shape != "DURATION":
            if given and self.kind in kinegraph.EASES and not self.options.is_repeat:
                shape = base.item_name(kstack.SHAPE_ITEMS, self.shape)
                raise ValueError(f"{' and '.join(given)} apply to shape Durations only, not {shape}: "
                                 f"choose shape DURATION or leave the frames out")
            return
        if given:
            return
        third = shortest_segment(targets) / 3.0
        self.ease_in_frames = self.ease_out_frames = third

    def recipe(self, context: bpy.types.Context) -> dict[str, Any]:
        """The recipe from the operator's properties (sketch: given samples, else the panel's curve)."""
        recipe = {name: getattr(self, name) for name in kstack.RECIPE_FIELDS
                  if name not in ("frame_start", "frame_end", "mute")}
        recipe["mute"] = False
        for name in ("slope_start", "slope_end", "tension", "ease_in_frames", "ease_out_frames", "jump_at"):
            if abs(recipe[name]) >= FLOAT32_MAX:  # Blender stores ±inf in a float property as ±FLT_MAX
                raise ValueError(f"{name} must be finite, got {recipe[name]:g}")
        recipe["sketch"] = [(p.t, p.a) for p in self.sketch]
        if self.kind == "SKETCHED" and not recipe["sketch"]:

            recipe["sketch"] = kstack.sketch_samples(context.scene)
        return recipe

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "kind")
        draw_kind_fields(layout, self)
        if self.kind == "SKETCHED":
            layout.prop(self, "tolerance")

    @guard.atomic
    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            targets = self.targets(context)
            for target in targets:
                guard.editable_id(target.action, allow_override=False)
            guard.finite_keys([target.fcurve for target in targets])
            if self.kind in kinegraph.EASES:
                self.choose_durations(targets)
            recipe = self.recipe(context)
            planned = plan(targets, recipe)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        # F-curves with a stack first: adding a stack may move the others in memory
        for target, p in sorted(zip(targets, planned), key=lambda row: row[1].stack is None):
            kstack.apply(target.action, target.slot, target.fcurve, p.recipes, p.composed, p.stack, p.original)
        text = f"{base.item_name(kstack.KIND_ITEMS, self.kind)} kinegraph on {len(targets)} F-curve(s)"
        base.report(self, context, text)
        return {"FINISHED"}


class KEYANIM_OT_remove_kinegraph(_Target, Operator):
    """Remove kinegraphs from the selected key segments (or an explicit target) and restore the original keys"""

    bl_idname = "keyanim.remove_kinegraph"
    bl_label = "Remove Kinegraph"
    bl_options = {"REGISTER", "UNDO"}

    restore: BoolProperty(name="Restore Keys", default=True,
                          description="Put the original keys back (off: keep the current keys and forget every "
                          "kinegraph recipe of the F-curve, like applying a modifier)")

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            targets = self.targets(context)
            for target in targets:
                guard.editable_id(target.action, allow_override=False)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        stacks_of = Stacks(targets)
        found = []
        for t in targets:
            stack = stacks_of.get(t.action, kstack.stack_key(t.slot, t.fcurve.data_path, t.fcurve.array_index))
            if stack is not None:
                found.append((t, stack))
        if not found:
            self.report({"ERROR"}, "no KeyAnim kinegraph on these F-curves")
            return {"CANCELLED"}
        spans = [(min(r[0] for r in t.ranges), max(r[1] for r in t.ranges)) for t, _ in found]
        for (target, stack), (lo, hi) in zip(found, spans):
            keeps = any(not kstack.overlaps(layer, lo, hi) for layer in stack.layers)
            if self.restore and keeps and kstack.edited(target.fcurve, stack):
                self.report({"ERROR"}, f"F-curve {target.fcurve.data_path}[{target.fcurve.array_index}]: "
                            f"{kstack.EDITED}")
                return {"CANCELLED"}
        by_action: dict[int, tuple[bpy.types.Action, list]] = {}
        for (target, stack), (lo, hi) in zip(found, spans):
            entry = by_action.setdefault(target.action.as_pointer(), (target.action, []))
            entry[1].append((target.fcurve, stack, lo, hi))
        removed = sum(kstack.remove_many(action, items, self.restore) for action, items in by_action.values())
        targets = [t for t, _ in found]
        base.report(self, context, f"removed {removed} kinegraph(s) from {len(targets)} F-curve(s)")
        return {"FINISHED"}


_CLASSES = (KeyAnimSketchSample, KEYANIM_OT_apply_kinegraph, KEYANIM_OT_remove_kinegraph)


register, unregister = bpy.utils.register_classes_factory(_CLASSES)

"""KeyAnim's kinegraph modifier stack: recipes stored on the Action, regenerated into native keys.

Blender's F-modifier types are fixed in C, so a kinegraph is kept as a recipe on the Action
(`Action.keyanim_kinegraphs`, one stack per F-curve, keyed by slot, data path and index) beside a
backup of the F-curve's original keys (`keys.backup_keys`). The native keys are always recomposed
from the original keys and the enabled recipes, so re-applying is idempotent and removing the last
recipe restores the original keys exactly. Each recipe acts on the original key segments inside its
frame range; where ranges overlap, the later recipe wins. Keys on the border of a changed range get
FREE handles on both sides (their unchanged side keeps its position), so that Blender's automatic
handles never move a segment outside the range.
"""

from __future__ import annotations

import hashlib
from typing import Any, Iterable, Optional

import bpy
import numpy as np
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy.types import PropertyGroup

from ..core import kinegraph
from . import compat, keys

MAX_KEY = 63  # ID property names are limited to 63 characters
RECIPE_FIELDS = ("kind", "shape", "slopes", "slope_start", "slope_end", "tension", "ease_in_frames",
                 "ease_out_frames", "jump_at", "tolerance", "frame_start", "frame_end", "mute")

KIND_ITEMS = [
    ("HOLD", "Hold", "Keep the start value until the end key (CONSTANT keys)"),
    ("LINEAR", "Linear", "Straight line between the keys"),
    ("EASE_IN", "Ease In", "Slow in: start slowly"),
    ("EASE_OUT", "Ease Out", "Slow out: end slowly"),
    ("EASE_IN_OUT", "Ease In and Out", "Start and end slowly"),
    ("SPLINE", "Spline", "Cubic with start/end slopes, explicit or from the neighbouring keys"),
    ("JUMP", "Jump", "Step from the start to the end value at a chosen point (CONSTANT keys)"),
    ("SKETCHED", "Sketched", "A hand-drawn curve, fitted with few Bézier keys"),
]
SHAPE_ITEMS = [
    ("QUADRATIC", "Quadratic", "Quadratic ease (native QUAD easing)"),
    ("SINE", "Sine", "Sinusoidal ease (native SINE easing)"),
    ("CUBIC", "Cubic", "Cubic ease: in T³, out 1-(1-T)³, in+out 3T²-2T³ (Bézier keys)"),
    ("DURATION", "Durations", "Accelerate over the ease-in frames, cruise, decelerate over the ease-out frames"),
]
SLOPE_ITEMS = [
    ("EXPLICIT", "Explicit", "Slopes m and n given in normalized time (1 = the straight line)"),
    ("AUTO", "Auto", "Slopes along the line from the previous to the next key, scaled by 1 - tension"),
]


def _changed(layer: "KeyAnimKinegraph", context: bpy.types.Context) -> None:
    """Property update: recompose the F-curve that owns this recipe."""
    stack = stack_of(layer)
    if stack is not None:
        regenerate(layer.id_data, stack)


class KeyAnimSketchPoint(PropertyGroup):
    """One sample (T, α) of a sketched kinegraph."""

    t: FloatProperty(name="T", min=0.0, max=1.0, update=_changed)
    a: FloatProperty(name="Alpha", update=_changed)


class KeyAnimKinegraph(PropertyGroup):
    """One kinegraph recipe: kind, parameters and the frame range it acts on."""

    kind: EnumProperty(name="Kind", items=KIND_ITEMS, default="EASE_IN_OUT", update=_changed)
    shape: EnumProperty(name="Shape", items=SHAPE_ITEMS, default="QUADRATIC", update=_changed)
    slopes: EnumProperty(name="Slopes", items=SLOPE_ITEMS, default="EXPLICIT", update=_changed)
    slope_start: FloatProperty(name="Start Slope", description="m: dα/dT at the start key", default=0.0,
                               update=_changed)
    slope_end: FloatProperty(name="End Slope", description="n: dα/dT at the end key", default=0.0, update=_changed)
    tension: FloatProperty(name="Tension", description="Auto slopes are scaled by 1 - tension", default=0.0,
                           soft_min=-1.0, soft_max=1.0, update=_changed)
    ease_in_frames: FloatProperty(name="Ease In Frames", default=0.0, soft_min=0.0, update=_changed)
    ease_out_frames: FloatProperty(name="Ease Out Frames", default=0.0, soft_min=0.0, update=_changed)
    jump_at: FloatProperty(name="Jump At", description="Where the jump happens, 0..1 of the segment",
                           default=0.5, soft_min=0.0, soft_max=1.0, update=_changed)
    tolerance: FloatProperty(name="Tolerance", description="Fit error bound of SKETCHED, in α (fraction of the "
                             "segment's value change)", default=kinegraph.DEFAULT_TOL, min=1e-7, max=0.1,
                             precision=6, update=_changed)
    frame_start: FloatProperty(name="Start", update=_changed)
    frame_end: FloatProperty(name="End", update=_changed)
    mute: BoolProperty(name="Mute", description="Leave this recipe out", default=False, update=_changed)
    sketch: CollectionProperty(type=KeyAnimSketchPoint)


class KeyAnimKinegraphStack(PropertyGroup):
    """The kinegraph recipes of one F-curve; `name` is the stack key slot|data_path|index."""

    slot: StringProperty(name="Slot")
    data_path: StringProperty(name="Data Path")
    array_index: IntProperty(name="Index")
    layers: CollectionProperty(type=KeyAnimKinegraph)
    active: IntProperty(name="Active Kinegraph", default=0)
    error: StringProperty(name="Error", description="Why the last regeneration failed", default="")
    written: StringProperty(name="Written Keys", description="Fingerprint of the keys KeyAnim last wrote",
                            default="")


def stack_key(slot: str, data_path: str, index: int) -> str:
    """Name of the stack (and of the key backup) of one F-curve; hashed when longer than an ID property name."""
    key = f"{slot}|{data_path}|{index}"
    if len(key) <= MAX_KEY:
        return key
    digest = hashlib.sha1(key.encode()).hexdigest()[:16]
    return f"{slot[:MAX_KEY - 40]}|{digest}|{data_path[-12:]}|{index}"[-MAX_KEY:]


def stack_of(layer: KeyAnimKinegraph) -> Optional[KeyAnimKinegraphStack]:
    """The stack that holds `layer` (from its RNA path on the Action)."""
    path = layer.path_from_id()
    head = path.split(".layers[", 1)[0]
    try:
        return layer.id_data.path_resolve(head)
    except ValueError:
        return None


def recipe_of(layer: KeyAnimKinegraph) -> dict[str, Any]:
    """A recipe as a plain dict (what compose() takes)."""
    recipe = {name: getattr(layer, name) for name in RECIPE_FIELDS}
    recipe["sketch"] = [(p.t, p.a) for p in layer.sketch]
    return recipe


def _core_kwargs(recipe: dict[str, Any]) -> dict[str, Any]:
    """Keyword arguments of kinegraph.plan_keys for one recipe."""
    sketch = recipe.get("sketch") or []
    samples = (np.array([p[0] for p in sketch]), np.array([p[1] for p in sketch])) if sketch else None
    return dict(shape=recipe["shape"], slopes=recipe["slopes"], m=recipe["slope_start"], n=recipe["slope_end"],
                tension=recipe["tension"], jump_at=recipe["jump_at"], samples=samples,
                ease_in_frames=recipe["ease_in_frames"], ease_out_frames=recipe["ease_out_frames"],
                tol=recipe["tolerance"])


def segments_in(frames: np.ndarray, frame_start: float, frame_end: float) -> np.ndarray:
    """Which key segments lie inside [frame_start, frame_end] (both keys inside)."""
    eps = 1e-4
    return (frames[:-1] >= frame_start - eps) & (frames[1:] <= frame_end + eps)


def compose(original: keys.KeyData, recipes: Iterable[dict[str, Any]]) -> keys.KeyData:
    """The keys that `recipes` make of `original` (ValueError from the core if a recipe is bad)."""
    recipes = list(recipes)
    f, v = original.frames, original.values
    n = len(f)
    owner = np.full(max(n - 1, 0), -1)
    for li, recipe in enumerate(recipes):
        if not recipe.get("mute") and n > 1:
            owner[segments_in(f, recipe["frame_start"], recipe["frame_end"])] = li
    co, hl, hr = original.co.copy(), original.handle_left.copy(), original.handle_right.copy()
    enums = {name: np.array(values, dtype=object) for name, values in original.enums.items()}
    floats = {name: values.copy() for name, values in original.floats.items()}
    left_new = np.zeros(n, dtype=bool)
    right_new = np.zeros(n, dtype=bool)
    extra: list[tuple[keys.KeyData, np.ndarray, np.ndarray]] = []
    for li in np.unique(owner[owner >= 0]):
        recipe = recipes[li]
        plan = kinegraph.plan_keys(f, v, owner == li, recipe["kind"], **_core_kwargs(recipe))
        hk = keys.hermite_keys(plan.frames, plan.values, plan.slopes_in, plan.slopes_out,
                               plan.interpolation, plan.easing)
        pos = np.flatnonzero(plan.source >= 0)
        left = np.zeros(n, dtype=bool)
        left[1:] = owner == li
        right = np.zeros(n, dtype=bool)
        right[:-1] = owner == li
        hl[left] = hk.handle_left[pos[left]]
        hr[right] = hk.handle_right[pos[right]]
        enums["interpolation"][right] = np.array(hk.enums["interpolation"], dtype=object)[pos[right]]
        enums["easing"][right] = np.array(hk.enums["easing"], dtype=object)[pos[right]]
        left_new |= left
        right_new |= right
        inserted = np.flatnonzero(plan.source < 0)
        if len(inserted):
            # inserted key j belongs to the segment of the last original key before it
            seg_start = np.maximum.accumulate(np.where(plan.source >= 0, plan.source, -1))[inserted]
            extra.append((hk, inserted, seg_start))
    touched = left_new | right_new
    enums["handle_left_type"][touched] = "FREE"
    enums["handle_right_type"][touched] = "FREE"
    parts_co, parts_hl, parts_hr = [co], [hl], [hr]
    parts_enum = {name: [vals] for name, vals in enums.items()}
    parts_float = {name: [vals] for name, vals in floats.items()}
    for hk, rows, seg_start in extra:
        parts_co.append(hk.co[rows]), parts_hl.append(hk.handle_left[rows]), parts_hr.append(hk.handle_right[rows])
        for name in parts_enum:
            if name == "type":  # keys KeyAnim inserted show as Generated in the editors
                parts_enum[name].append(np.full(len(rows), "GENERATED", dtype=object))
            elif name in hk.enums:
                parts_enum[name].append(np.array(hk.enums[name], dtype=object)[rows])
            else:
                parts_enum[name].append(enums[name][seg_start])
        for name in parts_float:
            parts_float[name].append(floats[name][seg_start])
    out_enums = {name: list(np.concatenate(p)) for name, p in parts_enum.items()}
    return keys.KeyData(np.concatenate(parts_co), np.concatenate(parts_hl), np.concatenate(parts_hr),
                        out_enums, {name: np.concatenate(p) for name, p in parts_float.items()})


def find_stack(action: bpy.types.Action, slot: str, data_path: str, index: int) -> Optional[KeyAnimKinegraphStack]:
    """The stack of one F-curve, or None."""
    return action.keyanim_kinegraphs.get(stack_key(slot, data_path, index))


def fcurve_of(action: bpy.types.Action, stack: KeyAnimKinegraphStack) -> Optional[bpy.types.FCurve]:
    """The F-curve a stack belongs to, or None if it is gone."""
    curves = compat.action_fcurves(action, stack.slot)
    return curves.find(stack.data_path, index=stack.array_index) if curves else None


def original_keys(action: bpy.types.Action, key: str) -> Optional[keys.KeyData]:
    """The backed-up original keys of one F-curve, or None."""
    store = action.get(keys.BACKUP_PROP)
    if store is None or key not in store:
        return None
    return keys.KeyData.from_dict(store[key])


def fingerprint(fcurve: bpy.types.FCurve) -> str:
    """Digest of the F-curve's key positions and handles, to notice keys edited by hand."""
    points = fcurve.keyframe_points
    digest = hashlib.sha1()
    for name in ("co", "handle_left", "handle_right"):
        buf = np.empty(2 * len(points), dtype=np.float32)
        points.foreach_get(name, buf)
        digest.update(buf.tobytes())
    return digest.hexdigest()


EDITED = "its keys were edited since KeyAnim wrote them: bake them (Remove Kinegraph, Restore Keys off) first"


def edited(fcurve: bpy.types.FCurve, stack: Optional[KeyAnimKinegraphStack]) -> bool:
    """Whether the keys differ from what KeyAnim last wrote (a regeneration would throw the edit away)."""
    return stack is not None and bool(stack.written) and fingerprint(fcurve) != stack.written


def _write(fcurve: bpy.types.FCurve, stack: KeyAnimKinegraphStack, result: keys.KeyData) -> None:
    """Write the composed keys and remember their fingerprint."""
    stack.error = ""
    keys.write_keys(fcurve, result)
    stack.written = fingerprint(fcurve)


def regenerate(action: bpy.types.Action, stack: KeyAnimKinegraphStack) -> bool:
    """Recompose one F-curve from its original keys and its recipes; False (with stack.error) on failure."""
    fcurve = fcurve_of(action, stack)
    original = original_keys(action, stack.name)
    if fcurve is None or original is None:
        stack.error = "the F-curve or its original keys are gone"
        return False
    if edited(fcurve, stack):
        stack.error = f"not regenerated: {EDITED}"
        return False
    try:
        result = compose(original, (recipe_of(layer) for layer in stack.layers))
    except ValueError as exc:
        stack.error = str(exc)
        return False
    _write(fcurve, stack, result)
    return True


def _fill(layer: KeyAnimKinegraph, recipe: dict[str, Any]) -> None:
    """Copy a recipe dict into a layer without triggering one regeneration per field."""
    for name in RECIPE_FIELDS:
        layer[name] = recipe[name] if not isinstance(recipe[name], str) else \
            layer.bl_rna.properties[name].enum_items[recipe[name]].value
    layer.sketch.clear()
    for t, a in recipe.get("sketch") or []:
        point = layer.sketch.add()
        point["t"], point["a"] = float(t), float(a)


_LOOK_UP: Any = object()


def apply(action: bpy.types.Action, slot: str, fcurve: bpy.types.FCurve, recipes: list[dict[str, Any]],
          composed: Optional[keys.KeyData] = None, stack: Any = _LOOK_UP) -> KeyAnimKinegraphStack:
    """Add `recipes` (one per frame range) to the F-curve's stack, dropping recipes they cover, and write its keys.

    `composed` is what compose() gives for the new stack and `stack` the F-curve's stack or None, if the
    caller has them already (saves a second pass and a linear name look-up per F-curve).
    """
    key = stack_key(slot, fcurve.data_path, fcurve.array_index)
    keys.backup_keys(fcurve, action, key)
    if stack is _LOOK_UP:
        stack = action.keyanim_kinegraphs.get(key)
    if stack is None:
        stack = action.keyanim_kinegraphs.add()
        stack.name, stack.slot, stack.data_path, stack.array_index = key, slot, fcurve.data_path, fcurve.array_index
    for recipe in recipes:
        lo, hi = recipe["frame_start"], recipe["frame_end"]
        for i in reversed(range(len(stack.layers))):
            layer = stack.layers[i]
            if layer.frame_start >= lo - 1e-4 and layer.frame_end <= hi + 1e-4:
                stack.layers.remove(i)
        _fill(stack.layers.add(), recipe)
    stack.active = len(stack.layers) - 1
    if composed is not None:
        _write(fcurve, stack, composed)
    elif not regenerate(action, stack):
        raise ValueError(stack.error)
    return stack


def overlaps(layer: KeyAnimKinegraph, frame_start: Optional[float], frame_end: Optional[float]) -> bool:
    """Whether a recipe's range shares a segment with [frame_start, frame_end] (None: every recipe does)."""
    if frame_start is None or frame_end is None:
        return True
    return layer.frame_start < frame_end - 1e-4 and layer.frame_end > frame_start + 1e-4


def remove(action: bpy.types.Action, slot: str, fcurve: bpy.types.FCurve, frame_start: Optional[float] = None,
           frame_end: Optional[float] = None, restore: bool = True) -> int:
    """Remove recipes overlapping the range (all if None); restore the original keys when none is left.

    With restore=False the current keys are kept (like applying a modifier) and the recipes are forgotten.
    Returns how many recipes were removed.
    """
    key = stack_key(slot, fcurve.data_path, fcurve.array_index)
    stack = action.keyanim_kinegraphs.get(key)
    if stack is None:
        return 0
    removed = 0
    for i in reversed(range(len(stack.layers))):
        layer = stack.layers[i]
        if overlaps(layer, frame_start, frame_end):
            stack.layers.remove(i)
            removed += 1
    if len(stack.layers) and restore:
        regenerate(action, stack)
        return removed
    if restore:
        keys.restore_keys(fcurve, action, key)
    else:
        store = action.get(keys.BACKUP_PROP)
        if store is not None and key in store:
            del store[key]
    action.keyanim_kinegraphs.remove(action.keyanim_kinegraphs.find(key))
    return removed


_CLASSES = (KeyAnimSketchPoint, KeyAnimKinegraph, KeyAnimKinegraphStack)


def register() -> None:
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Action.keyanim_kinegraphs = CollectionProperty(type=KeyAnimKinegraphStack)


def unregister() -> None:
    del bpy.types.Action.keyanim_kinegraphs
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)

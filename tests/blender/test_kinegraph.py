"""Kinegraphs written as native keys: Blender's own fcurve.evaluate against the core formulas, the stack
(idempotence, exact removal, save/reload), other ID types, the selected-keys mode and every bad input."""

from __future__ import annotations

import importlib
import math
import tempfile
from pathlib import Path
from types import SimpleNamespace

import bpy
import numpy as np
import pytest

from .conftest import MODULE, armature_object
from .layout_stub import Layout

FRAMES = np.array([1.0, 11.0, 21.0, 41.0, 48.0])  # unequal spacing on purpose
VALUES = np.array([0.0, 2.0, 2.5, -1.0, 3.0])
RANGE = VALUES.max() - VALUES.min()
SUB = 200  # subframes per segment
SKETCH = [(0.0, 0.0), (0.2, 0.35), (0.45, 0.3), (0.7, 0.9), (1.0, 1.0)]
MAX_ERR: dict[str, float] = {}


def _mod(name: str):
    return importlib.import_module(f"{MODULE}.{name}")


@pytest.fixture
def kg(keyanim):
    return _mod("keyanim_addon.core.kinegraph.graphs")


@pytest.fixture
def stack_mod(keyanim):
    return _mod("keyanim_addon.blender.kinegraph")


def _keyed_object(name: str = "Ball", frames=FRAMES, values=VALUES, data_path="location", index=0):
    obj = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(obj)
    for f, v in zip(frames, values):
        getattr(obj, data_path)[index] = v
        obj.keyframe_insert(data_path, index=index, frame=float(f))
    return obj


def _fcurve(keyanim, obj, data_path="location", index=0):
    return next(fc for fc in keyanim.fcurves(obj) if fc.data_path == data_path and fc.array_index == index)


def _samples(frames=FRAMES) -> np.ndarray:
    return np.concatenate([np.linspace(a, b, SUB, endpoint=False) for a, b in zip(frames[:-1], frames[1:])]
                          + [frames[-1:]])


def _expected(kg, kind: str, t: np.ndarray, frames=FRAMES, values=VALUES, **kw) -> np.ndarray:
    """The core's kinegraph value at frames t, segment by segment: v0 + (v1 - v0)·α((t - t0)/L)."""
    i = np.clip(np.searchsorted(frames, t, side="right") - 1, 0, len(frames) - 2)
    t0, t1, v0, v1 = frames[i], frames[i + 1], values[i], values[i + 1]
    if kind == "SPLINE" and kw.get("slopes") == "AUTO":
        s = kg.auto_slopes(frames, values, kw.get("tension", 0.0))
        return kg.hermite_values(t, t0, t1, v0, v1, s[i], s[i + 1])
    out = np.empty_like(t)
    core_kw = {k: v for k, v in kw.items() if k not in ("slopes", "tension", "tolerance")}
    if "slope_start" in core_kw:
        core_kw["m"], core_kw["n"] = core_kw.pop("slope_start"), core_kw.pop("slope_end")
    if "sketch" in core_kw:
        sk = core_kw.pop("sketch")
        core_kw["samples"] = (np.array([p[0] for p in sk]), np.array([p[1] for p in sk]))
    for j in range(len(frames) - 1):
        sel = i == j
        L = frames[j + 1] - frames[j]
        out[sel] = v0[sel] + (v1[sel] - v0[sel]) * kg.alpha(kind, (t[sel] - frames[j]) / L, length=L, **core_kw)
    return out


def _apply(obj, kind: str, **kw) -> set:
    op_kw = dict(kw)
    if "sketch" in op_kw:
        op_kw["sketch"] = [{"name": "", "t": t, "a": a} for t, a in op_kw["sketch"]]
    return bpy.ops.keyanim.apply_kinegraph(object=obj.name, data_path="location", index=0, kind=kind, **op_kw)


CASES = [
    ("HOLD", {}), ("LINEAR", {}), ("JUMP", {"jump_at": 0.3}),
    ("SPLINE", {"slopes": "EXPLICIT", "slope_start": 2.0, "slope_end": -0.5}),
    ("SPLINE", {"slopes": "AUTO", "tension": 0.0}), ("SPLINE", {"slopes": "AUTO", "tension": 0.4}),
    ("SKETCHED", {"sketch": SKETCH, "tolerance": 1e-6}),
] + [(k, {"shape": s}) for k in ("EASE_IN", "EASE_OUT", "EASE_IN_OUT") for s in ("QUADRATIC", "SINE", "CUBIC")] + [
    ("EASE_IN", {"shape": "DURATION", "ease_in_frames": 4.0}),
    ("EASE_OUT", {"shape": "DURATION", "ease_out_frames": 6.5}),
    ("EASE_IN_OUT", {"shape": "DURATION", "ease_in_frames": 3.0, "ease_out_frames": 4.0}),
]


@pytest.mark.parametrize("kind, kw", CASES, ids=[f"{k}-{'-'.join(map(str, v.values()))[:30]}" for k, v in CASES])
def test_evaluate_matches_core(keyanim, clean_scene, kg, kind, kw) -> None:
    obj = _keyed_object()
    assert _apply(obj, kind, **kw) == {"FINISHED"}
    fc = _fcurve(keyanim, obj)
    t = _samples()
    got = keyanim.evaluate(fc, t)
    want = _expected(kg, kind, t, **kw)
    ok = np.ones_like(t, dtype=bool)
    if kind in ("HOLD", "JUMP"):  # the step itself: keep clear of float32 frame round-off at the jump
        j = 1.0 if kind == "HOLD" else kw["jump_at"]
        steps = FRAMES[:-1] + j * np.diff(FRAMES)
        ok = np.min(np.abs(t[:, None] - steps[None, :]), axis=1) > 1e-3
    err = np.abs(got - want)[ok].max() / RANGE
    MAX_ERR[f"{kind} {kw}"] = err
    print(f"{kind} {kw}: max |evaluate - core| = {err:.2e} of the value range, {len(fc.keyframe_points)} keys")
    # Measured on bpy 5.0.1: 0 (HOLD/JUMP/LINEAR) to 2.3e-7 (cubic Bézier forms), SKETCHED at tol 1e-6: 9e-7.
    assert err <= 1e-5
    if kind in ("EASE_IN", "EASE_OUT", "EASE_IN_OUT") and kw["shape"] in ("QUADRATIC", "SINE"):
        modes = {(k.interpolation, k.easing) for k in fc.keyframe_points[:-1]}
        assert modes == {({"QUADRATIC": "QUAD", "SINE": "SINE"}[kw["shape"]], kind)}
        assert len(fc.keyframe_points) == len(FRAMES)
    if kind in ("HOLD", "JUMP"):
        assert {k.interpolation for k in fc.keyframe_points[:-1]} == {"CONSTANT"}
    types = [k.type for k in fc.keyframe_points]
    inserted = ~np.isin([k.co[0] for k in fc.keyframe_points], FRAMES)
    assert all(ty == "GENERATED" for ty, new in zip(types, inserted) if new)
    assert all(ty == "KEYFRAME" for ty, new in zip(types, inserted) if not new)
    if kind == "SPLINE" or kw.get("shape") in ("CUBIC", "DURATION"):
        assert {k.interpolation for k in fc.keyframe_points} == {"BEZIER"}
        assert {k.handle_left_type for k in fc.keyframe_points} == {"FREE"}


def test_sketched_default_tolerance_and_few_keys(keyanim, clean_scene, kg) -> None:
    obj = _keyed_object()
    assert _apply(obj, "SKETCHED", sketch=SKETCH) == {"FINISHED"}
    fc = _fcurve(keyanim, obj)
    t = _samples()
    err = np.abs(keyanim.evaluate(fc, t) - _expected(kg, "SKETCHED", t, sketch=SKETCH))
    i = np.clip(np.searchsorted(FRAMES, t, side="right") - 1, 0, 3)
    seg_change = np.abs(np.diff(VALUES))[i]
    # bound: 1e-4 of each segment's value change (+ float32); measured 8.6e-5 of the change
    assert np.all(err <= 1e-4 * seg_change + 1e-6 * RANGE), (err / seg_change).max()
    assert len(fc.keyframe_points) <= 1 + 4 * 4  # at most 4 Bézier pieces per segment for a 5-sample sketch


def test_other_id_types(keyanim, clean_scene, kg) -> None:
    """A material node input (color, index 1), a shape key value and a custom property."""
    mat = bpy.data.materials.new("KgMat")
    if mat.node_tree is None:  # 4.x; 5.0 materials always have nodes
        mat.use_nodes = True
    tree = mat.node_tree
    path = 'nodes["Principled BSDF"].inputs[0].default_value'
    socket = tree.nodes["Principled BSDF"].inputs[0]
    for f, v in ((1, 0.1), (21, 0.9)):
        socket.default_value[1] = v
        tree.keyframe_insert(path, index=1, frame=f)
    assert bpy.ops.keyanim.apply_kinegraph(object=mat.name, id_type="MATERIAL_NODES", data_path=path, index=1,
                                           kind="EASE_IN_OUT", shape="SINE") == {"FINISHED"}
    fc = next(fc for fc in keyanim.fcurves(tree) if fc.data_path == path and fc.array_index == 1)
    t = np.linspace(1, 21, 201)
    want = 0.1 + 0.8 * kg.alpha("EASE_IN_OUT", (t - 1) / 20, shape="SINE")
    assert np.abs(keyanim.evaluate(fc, t) - want).max() < 1e-6

    mesh = bpy.data.meshes.new("KgMesh")
    obj = bpy.data.objects.new("KgShaped", mesh)
    bpy.context.scene.collection.objects.link(obj)
    obj.shape_key_add(name="Basis")
    block = obj.shape_key_add(name="Open")
    for f, v in ((1, 0.0), (11, 1.0), (31, 0.2)):
        block.value = v
        block.keyframe_insert("value", frame=f)
    key = mesh.shape_keys
    assert bpy.ops.keyanim.apply_kinegraph(object=key.name, id_type="SHAPE_KEY", data_path='key_blocks["Open"].value',
                                           index=-1, kind="SPLINE", slopes="AUTO") == {"FINISHED"}
    fc = keyanim.fcurves(key)[0]
    fr, va = np.array([1.0, 11.0, 31.0]), np.array([0.0, 1.0, 0.2])
    t = _samples(fr)
    assert np.abs(keyanim.evaluate(fc, t) - _expected(kg, "SPLINE", t, fr, va, slopes="AUTO")).max() < 1e-6

    obj["amount"] = 0.0
    for f, v in ((1, 5.0), (25, -5.0)):
        obj["amount"] = v
        obj.keyframe_insert('["amount"]', frame=f)
    assert bpy.ops.keyanim.apply_kinegraph(object=obj.name, data_path='["amount"]', index=0, kind="EASE_OUT",
                                           shape="DURATION", ease_out_frames=8) == {"FINISHED"}


def test_only_segments_in_range_change(keyanim, clean_scene) -> None:
    obj = _keyed_object()
    fc = _fcurve(keyanim, obj)
    t = _samples()
    before = keyanim.evaluate(fc, t)
    assert bpy.ops.keyanim.apply_kinegraph(object=obj.name, data_path="location", index=0, kind="SPLINE",
                                           slope_start=3.0, slope_end=3.0, frame_start=11, frame_end=21) == {"FINISHED"}
    after = keyanim.evaluate(fc, t)
    outside = (t <= 11) | (t >= 21)
    assert np.abs(after - before)[outside].max() == 0.0
    assert np.abs(after - before)[~outside].max() > 0.1


def test_apply_twice_is_idempotent_and_remove_restores_exactly(keyanim, clean_scene) -> None:
    obj = _keyed_object()
    fc = _fcurve(keyanim, obj)
    keys = importlib.import_module(f"{MODULE}.keyanim_addon.blender.keys")
    original = keys.read_keys(fc)
    _apply(obj, "EASE_IN_OUT", shape="DURATION", ease_in_frames=3.0, ease_out_frames=2.0)
    first = keys.read_keys(fc)
    _apply(obj, "EASE_IN_OUT", shape="DURATION", ease_in_frames=3.0, ease_out_frames=2.0)
    second = keys.read_keys(fc)
    assert first.to_dict() == second.to_dict()
    assert len(obj.animation_data.action.keyanim_kinegraphs[0].layers) == 1
    bpy.ops.keyanim.apply_kinegraph(object=obj.name, data_path="location", index=0, kind="JUMP", frame_start=21,
                                    frame_end=48)
    assert len(obj.animation_data.action.keyanim_kinegraphs[0].layers) == 2
    assert bpy.ops.keyanim.remove_kinegraph(object=obj.name, data_path="location", index=0) == {"FINISHED"}
    assert keys.read_keys(fc).to_dict() == original.to_dict()
    assert len(obj.animation_data.action.keyanim_kinegraphs) == 0
    assert "keyanim_backup" not in obj.animation_data.action or not obj.animation_data.action["keyanim_backup"]


def test_remove_one_range_keeps_the_other(keyanim, clean_scene, kg) -> None:
    obj = _keyed_object()
    fc = _fcurve(keyanim, obj)
    t = _samples()
    before = keyanim.evaluate(fc, t)
    bpy.ops.keyanim.apply_kinegraph(object=obj.name, data_path="location", index=0, kind="LINEAR", frame_start=1,
                                    frame_end=21)
    bpy.ops.keyanim.apply_kinegraph(object=obj.name, data_path="location", index=0, kind="HOLD", frame_start=21,
                                    frame_end=48)
    bpy.ops.keyanim.remove_kinegraph(object=obj.name, data_path="location", index=0, frame_start=30, frame_end=40)
    after = keyanim.evaluate(fc, t)
    early = t <= 21
    assert np.abs(after[early] - _expected(kg, "LINEAR", t[early])).max() < 1e-6
    assert np.abs(after[~early] - before[~early]).max() < 1e-6


def test_recipe_survives_save_and_reload_and_stays_editable(keyanim, clean_scene, kg, stack_mod) -> None:
    obj = _keyed_object("Saved")
    keys = importlib.import_module(f"{MODULE}.keyanim_addon.blender.keys")
    original = keys.read_keys(_fcurve(keyanim, obj)).to_dict()
    _apply(obj, "SPLINE", slopes="EXPLICIT", slope_start=1.5, slope_end=0.5)
    path = Path(tempfile.mkdtemp()) / "kinegraph.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.data.objects["Saved"]
    action = obj.animation_data.action
    stack = action.keyanim_kinegraphs[0]
    layer = stack.layers[0]
    assert (layer.kind, layer.slope_start, layer.slope_end) == ("SPLINE", 1.5, 0.5)
    layer.slope_end = -1.0  # the update regenerates the keys
    fc = _fcurve(keyanim, obj)
    t = _samples()
    want = _expected(kg, "SPLINE", t, slope_start=1.5, slope_end=-1.0)
    assert np.abs(keyanim.evaluate(fc, t) - want).max() / RANGE < 1e-5
    assert bpy.ops.keyanim.remove_kinegraph(object="Saved", data_path="location") == {"FINISHED"}
    assert keys.read_keys(fc).to_dict() == original


def test_selected_keys_mode(keyanim, clean_scene, kg) -> None:
    """Graph Editor mode: only segments between selected keys; F-curves with different key counts each on their own."""
    obj = _keyed_object()
    for f, v in ((1, 0.0), (30, 4.0)):
        obj.location[1] = v
        obj.keyframe_insert("location", index=1, frame=f)
    fx, fy = _fcurve(keyanim, obj, index=0), _fcurve(keyanim, obj, index=1)
    for fc, selected in ((fx, (False, True, True, True, False)), (fy, (True, True))):
        for key, sel in zip(fc.keyframe_points, selected):
            key.select_control_point = sel
    t = _samples()
    before = keyanim.evaluate(fx, t)
    with bpy.context.temp_override(editable_fcurves=[fx, fy]):
        assert bpy.ops.keyanim.apply_kinegraph(kind="EASE_IN", shape="SINE") == {"FINISHED"}
    inside = (t >= 11) & (t <= 41)
    assert np.abs(keyanim.evaluate(fx, t)[inside] - _expected(kg, "EASE_IN", t[inside], shape="SINE")).max() < 1e-6
    assert np.abs(keyanim.evaluate(fx, t)[~inside] - before[~inside]).max() == 0.0
    ty = np.linspace(1, 30, 300)
    want_y = 4.0 * kg.alpha("EASE_IN", (ty - 1) / 29, shape="SINE")
    assert np.abs(keyanim.evaluate(fy, ty) - want_y).max() < 1e-6
    with bpy.context.temp_override(editable_fcurves=[fx, fy]):
        assert bpy.ops.keyanim.remove_kinegraph() == {"FINISHED"}
    assert np.abs(keyanim.evaluate(fx, t) - before).max() == 0.0


def _selection(fc) -> np.ndarray:
    """(keys, 3) select flags of control point, left and right handle."""
    out = np.empty((3, len(fc.keyframe_points)), dtype=bool)
    for row, name in zip(out, ("select_control_point", "select_left_handle", "select_right_handle")):
        fc.keyframe_points.foreach_get(name, row)
    return out.T


@pytest.mark.parametrize("kw", [dict(kind="EASE_IN_OUT", shape="QUADRATIC"), dict(kind="SPLINE", slopes="AUTO"),
                                dict(kind="EASE_IN_OUT", shape="DURATION", ease_in_frames=2.0, ease_out_frames=2.0)],
                         ids=["same-keys", "new-handles", "new-keys"])
def test_apply_and_remove_keep_the_key_selection(keyanim, clean_scene, kw) -> None:
    """The keys a kinegraph was applied to stay selected, the others unselected, as after Blender's own Key menu
    operators (so that a second kinegraph on the selection reaches the same segments); keys it adds are selected
    between selected keys; removing it gives back every key's selection."""
    obj = _keyed_object()
    fc = _fcurve(keyanim, obj)
    chosen = np.array([False, True, True, True, False])
    fc.keyframe_points.foreach_set("select_control_point", chosen)
    fc.keyframe_points.foreach_set("select_left_handle", chosen)
    fc.keyframe_points.foreach_set("select_right_handle", np.zeros(5, dtype=bool))
    before = _selection(fc)
    with bpy.context.temp_override(editable_fcurves=[fc]):
        assert bpy.ops.keyanim.apply_kinegraph(**kw) == {"FINISHED"}
    frames = np.array([key.co[0] for key in fc.keyframe_points])
    after = _selection(fc)
    old = np.isin(frames, FRAMES)
    assert np.array_equal(after[old], before)
    added = ~old
    if kw.get("shape") == "DURATION":
        assert added.sum() == 4                           # two ease keys in each selected segment
    inside = (frames > 11) & (frames < 41)
    assert np.array_equal(after[added, 0], inside[added]) and not after[added & ~inside].any()
    with bpy.context.temp_override(editable_fcurves=[fc]):
        assert bpy.ops.keyanim.apply_kinegraph(kind="LINEAR") == {"FINISHED"}
    t = _samples()
    linear = np.interp(t, FRAMES, VALUES)
    between = (t >= 11) & (t <= 41)
    assert np.abs(keyanim.evaluate(fc, t)[between] - linear[between]).max() < 1e-5
    with bpy.context.temp_override(editable_fcurves=[fc]):
        assert bpy.ops.keyanim.remove_kinegraph() == {"FINISHED"}
    assert np.array_equal(_selection(fc), before)


def _bad(call) -> str:
    with pytest.raises(RuntimeError) as info:
        call()
    return str(info.value)


def test_bad_input_changes_nothing(keyanim, clean_scene) -> None:
    obj = _keyed_object()
    keys = importlib.import_module(f"{MODULE}.keyanim_addon.blender.keys")
    compat = importlib.import_module(f"{MODULE}.keyanim_addon.blender.compat")
    fc = _fcurve(keyanim, obj)
    snapshot = keys.read_keys(fc).to_dict()
    op = bpy.ops.keyanim.apply_kinegraph
    base = dict(object=obj.name, data_path="location", index=0)
    cases = {
        "finite": dict(kind="SPLINE", slope_start=math.nan),
        "finite ": dict(kind="SPLINE", slope_end=math.inf),
        "negative": dict(kind="EASE_IN", shape="DURATION", ease_in_frames=-2.0),
        "longer than the segment": dict(kind="EASE_IN_OUT", shape="DURATION", ease_in_frames=6, ease_out_frames=5),
        "strictly between": dict(kind="JUMP", jump_at=1.5),
        "needs samples": dict(kind="SKETCHED"),
        "no key segment inside": dict(kind="LINEAR", frame_start=2, frame_end=9),
    }
    for reason, kw in cases.items():
        assert reason.strip() in _bad(lambda: op(**base, **kw))
    assert "no object named" in _bad(lambda: op(object="Nope", data_path="location"))
    assert "has no F-curve" in _bad(lambda: op(object=obj.name, data_path="scale"))
    assert keys.read_keys(fc).to_dict() == snapshot
    assert len(obj.animation_data.action.keyanim_kinegraphs) == 0

    one = compat.ensure_fcurve(obj, "location", 2)
    assert "no keys" in _bad(lambda: op(object=obj.name, data_path="location", index=2))
    one.keyframe_points.insert(5, 1.0)
    assert "only one key" in _bad(lambda: op(object=obj.name, data_path="location", index=2))
    obj.keyframe_insert("hide_viewport", frame=1)
    obj.keyframe_insert("hide_viewport", frame=9)
    assert "boolean property" in _bad(lambda: op(object=obj.name, data_path="hide_viewport", index=0))
    obj.keyframe_insert("rotation_mode", frame=1)
    obj.keyframe_insert("rotation_mode", frame=9)
    assert "enum property" in _bad(lambda: op(object=obj.name, data_path="rotation_mode", index=0))
    fc.lock = True
    assert "locked" in _bad(lambda: op(**base, kind="LINEAR"))
    fc.lock = False
    mod = fc.modifiers.new("NOISE")
    assert "F-modifiers" in _bad(lambda: op(**base, kind="LINEAR"))
    fc.modifiers.remove(mod)
    assert keys.read_keys(fc).to_dict() == snapshot
    assert "no KeyAnim kinegraph" in _bad(lambda: bpy.ops.keyanim.remove_kinegraph(**base))
    assert "no animation editor" in _bad(lambda: op(kind="LINEAR"))


def test_menu_entries_and_redo_options(keyanim) -> None:
    ui_kg = importlib.import_module(f"{MODULE}.keyanim_addon.ui.kinegraph")
    for menu in (bpy.types.GRAPH_MT_key, bpy.types.DOPESHEET_MT_key):
        assert ui_kg.menu_draw in menu.draw._draw_funcs
    for op in (bpy.types.KEYANIM_OT_apply_kinegraph, bpy.types.KEYANIM_OT_remove_kinegraph):
        assert {"REGISTER", "UNDO"} <= set(op.bl_options)


def test_preview_picture_follows_core(keyanim, clean_scene, kg) -> None:
    ui_kg = importlib.import_module(f"{MODULE}.keyanim_addon.ui.kinegraph")
    settings = bpy.context.scene.keyanim.kinegraph
    settings.kind = "SPLINE"
    settings.slope_start, settings.slope_end = 0.0, -1.0  # overshoots above 1
    bpy.data.images.remove(bpy.data.images[ui_kg.PREVIEW_IMAGE])  # as after opening a file
    assert bpy.ops.keyanim.kinegraph_preview() == {"FINISHED"}
    image = bpy.data.images[ui_kg.PREVIEW_IMAGE]
    w, h = ui_kg.PREVIEW_SIZE
    px = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(px)
    px = px.reshape(h, w, 4)
    lo, hi = ui_kg.PREVIEW_RANGE
    alpha = kg.alpha("SPLINE", np.linspace(0, 1, w), m=0.0, n=-1.0)
    rows = np.round((alpha - lo) / (hi - lo) * (h - 1)).astype(int)
    curve = (px[..., 0] > 0.9) & (px[..., 2] < 0.3)
    assert all(curve[rows[c], c] for c in range(w))
    assert curve[rows.max(), :].any() and rows.max() > round((1.0 - lo) / (hi - lo) * (h - 1))


def test_sketch_from_the_curve_widget(keyanim, clean_scene, kg) -> None:
    ui_kg = importlib.import_module(f"{MODULE}.keyanim_addon.ui.kinegraph")
    bpy.context.scene.keyanim.kinegraph.kind = "SKETCHED"  # creates the curve widget's node
    samples = ui_kg.sketch_samples(bpy.context.scene)
    assert len(samples) == ui_kg.SKETCH_SAMPLES and samples[0] == (0.0, 0.0) and abs(samples[-1][1] - 1) < 1e-6
    obj = _keyed_object()
    assert bpy.ops.keyanim.apply_kinegraph(object=obj.name, data_path="location", index=0, kind="SKETCHED",
                                           frame_start=1, frame_end=11) == {"FINISHED"}
    t = np.linspace(1, 11, 201)
    want = 2.0 * kg.alpha("SKETCHED", (t - 1) / 10, samples=tuple(np.array(samples).T))
    assert np.abs(keyanim.evaluate(_fcurve(keyanim, obj), t) - want).max() <= 1e-4 * 2.0 + 1e-6


def test_stack_edit_errors_mute_and_keep_keys(keyanim, clean_scene, kg) -> None:
    obj = _keyed_object()
    keys = importlib.import_module(f"{MODULE}.keyanim_addon.blender.keys")
    fc = _fcurve(keyanim, obj)
    original = keys.read_keys(fc).to_dict()
    _apply(obj, "EASE_IN", shape="DURATION", ease_in_frames=4.0)
    applied = keys.read_keys(fc).to_dict()
    stack = obj.animation_data.action.keyanim_kinegraphs[0]
    layer = stack.layers[0]
    layer.ease_in_frames = 50.0  # longer than every segment: reported on the stack, keys left as they were
    assert "longer than the segment" in stack.error
    assert keys.read_keys(fc).to_dict() == applied
    layer.ease_in_frames = 4.0
    assert stack.error == "" and keys.read_keys(fc).to_dict() == applied
    layer.mute = True
    assert keys.read_keys(fc).to_dict() == original
    layer.mute = False
    assert keys.read_keys(fc).to_dict() == applied
    keyanim.remove_kinegraph(obj.name, "location", 0, restore=False)  # bake: keep the keys, forget the recipe
    assert keys.read_keys(fc).to_dict() == applied
    assert len(obj.animation_data.action.keyanim_kinegraphs) == 0


def test_api_wrapper_sketch(keyanim, clean_scene, kg) -> None:
    obj = _keyed_object()
    T, a = np.array([0.0, 0.5, 1.0]), np.array([0.0, 0.8, 1.0])
    (fc,) = keyanim.apply_kinegraph(obj.name, "location", "SKETCHED", index=0, sketch=list(zip(T, a)),
                                    frame_start=1, frame_end=11)
    assert fc == _fcurve(keyanim, obj)
    t = np.linspace(1, 11, 201)
    want = 2.0 * kg.alpha("SKETCHED", (t - 1) / 10, samples=(T, a))
    assert np.abs(keyanim.evaluate(fc, t) - want).max() <= 2.0 * 1e-4 + 1e-6


def test_plays_the_same_without_keyanim(keyanim, clean_scene, kg) -> None:
    """The written keys are plain Blender data: with the extension disabled the file evaluates identically."""
    from .conftest import disable, enable

    obj = _keyed_object("Portable")
    _apply(obj, "EASE_IN_OUT", shape="DURATION", ease_in_frames=3.0, ease_out_frames=2.0)
    t = _samples()
    with_keyanim = keyanim.evaluate(_fcurve(keyanim, obj), t)
    path = Path(tempfile.mkdtemp()) / "portable.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    disable()
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path))
        assert "keyanim_kinegraphs" not in bpy.types.Action.bl_rna.properties
        obj = bpy.data.objects["Portable"]
        fc = obj.animation_data.action.layers[0].strips[0].channelbags[0].fcurves[0] \
            if hasattr(obj.animation_data.action, "layers") and obj.animation_data.action.layers \
            else obj.animation_data.action.fcurves[0]
        without = np.array([fc.evaluate(float(x)) for x in t])
    finally:
        enable()
    assert np.array_equal(with_keyanim, without)


def test_panels_menus_and_redo_draw(keyanim, clean_scene) -> None:
    """Every branch of the sidebar panels, the Key menu entry and the redo panel draws existing properties."""
    ui_kg = importlib.import_module(f"{MODULE}.keyanim_addon.ui.kinegraph")
    ops_mod = importlib.import_module(f"{MODULE}.operators.kinegraph")
    obj = _keyed_object()
    _apply(obj, "SPLINE", slopes="AUTO")
    fc = _fcurve(keyanim, obj)
    context = SimpleNamespace(scene=bpy.context.scene, active_editable_fcurve=fc)
    settings = bpy.context.scene.keyanim.kinegraph
    op_rna = bpy.ops.keyanim.apply_kinegraph.get_rna_type()
    for kind in ("EASE_IN_OUT", "SPLINE", "JUMP", "SKETCHED", "HOLD"):
        settings.kind = kind
        for shape, slopes in (("QUADRATIC", "EXPLICIT"), ("DURATION", "AUTO")):
            settings.shape, settings.slopes = shape, slopes
            layout = Layout()
            ui_kg.KEYANIM_PT_kinegraph.draw(SimpleNamespace(layout=layout), context)
            assert any("kind" in b.props for b in layout.buttons("keyanim.apply_kinegraph"))
            assert "layers" in layout.names("template_list")
            op_self = SimpleNamespace(layout=Layout(), bl_rna=op_rna, kind=kind, shape=shape, slopes=slopes)
            ops_mod.KEYANIM_OT_apply_kinegraph.draw(op_self, context)
            assert "kind" in op_self.layout.names("prop")
    assert "mapping" in _drawn_for(ui_kg, context, settings, "SKETCHED")
    layout = Layout()
    ui_kg.KEYANIM_PT_kinegraph_stack.draw(SimpleNamespace(layout=layout), context)
    assert "tension" in layout.names("prop") and "slope_start" not in layout.names()   # AUTO slopes: tension, no m, n
    assert ui_kg.KEYANIM_PT_kinegraph_stack.bl_category == "Modifiers"
    ui_kg.menu_draw(SimpleNamespace(layout=Layout()), context)
    for preset in ui_kg.PRESETS:
        assert bpy.ops.keyanim.kinegraph_preset(preset=preset) == {"FINISHED"}
    assert settings.kind == "HOLD"


def _drawn_for(ui_kg, context, settings, kind: str) -> list[str]:
    """The properties, operators and templates the Kinegraph panel draws for `kind`."""
    settings.kind = kind
    layout = Layout()
    ui_kg.KEYANIM_PT_kinegraph.draw(SimpleNamespace(layout=layout), context)
    return layout.names()


def test_keys_edited_by_hand_are_not_thrown_away(keyanim, clean_scene) -> None:
    obj = _keyed_object()
    keys = importlib.import_module(f"{MODULE}.keyanim_addon.blender.keys")
    fc = _fcurve(keyanim, obj)
    _apply(obj, "LINEAR", frame_start=1, frame_end=21)
    _apply(obj, "HOLD", frame_start=21, frame_end=48)
    fc.keyframe_points[1].co.y += 1.0  # the animator moves a key
    fc.update()
    edited = keys.read_keys(fc).to_dict()
    assert "edited since KeyAnim wrote them" in _bad(lambda: _apply(obj, "EASE_IN"))
    assert "edited since" in _bad(lambda: bpy.ops.keyanim.remove_kinegraph(
        object=obj.name, data_path="location", index=0, frame_start=1, frame_end=21))
    stack = obj.animation_data.action.keyanim_kinegraphs[0]
    stack.layers[0].kind = "EASE_OUT"  # a recipe edit in the sidebar does not overwrite the edit either
    assert "edited since" in stack.error
    assert keys.read_keys(fc).to_dict() == edited
    keyanim.remove_kinegraph(obj.name, "location", 0, restore=False)  # bake keeps the hand edit
    assert keys.read_keys(fc).to_dict() == edited


def test_pose_bone_channel(keyanim, clean_scene, kg) -> None:
    obj = armature_object("KgRig", [("Arm", (0, 0, 0), (0, 0, 1))])
    pbone = obj.pose.bones["Arm"]
    for f, v in ((1, 0.0), (13, 1.2), (30, -0.4)):
        pbone.rotation_euler[0] = v
        pbone.keyframe_insert("rotation_euler", index=0, frame=f)
    path = 'pose.bones["Arm"].rotation_euler'
    assert bpy.ops.keyanim.apply_kinegraph(object=obj.name, data_path=path, index=0, kind="EASE_IN_OUT",
                                           shape="CUBIC") == {"FINISHED"}
    fr, va = np.array([1.0, 13.0, 30.0]), np.array([0.0, 1.2, -0.4])
    t = _samples(fr)
    got = keyanim.evaluate(_fcurve(keyanim, obj, path, 0), t)
    assert np.abs(got - _expected(kg, "EASE_IN_OUT", t, fr, va, shape="CUBIC")).max() / 1.6 < 1e-6


def _editor(space: str) -> dict:
    """Context override for a real editor of type `space` (the bpy wheel has one window; `blender -b` has none)."""
    wm = bpy.context.window_manager
    if not wm.windows:
        pytest.skip("no window in this Blender (background executable): editor context cannot be built")
    window = wm.windows[0]
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    area.type = space
    region = next(r for r in area.regions if r.type == "WINDOW")
    return dict(window=window, area=area, region=region)


@pytest.mark.parametrize("space", ["GRAPH_EDITOR", "DOPESHEET_EDITOR"])
def test_in_a_real_editor_with_undo(keyanim, clean_scene, kg, space) -> None:
    """From the Key menu's context: selected segments of the visible F-curves; Ctrl+Z brings the keys back."""
    obj = _keyed_object()
    keys = importlib.import_module(f"{MODULE}.keyanim_addon.blender.keys")
    for o in bpy.context.scene.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj
    fc = _fcurve(keyanim, obj)
    for key, sel in zip(fc.keyframe_points, (True, True, True, False, False)):
        key.select_control_point = sel
    original = keys.read_keys(fc).to_dict()
    t = _samples()
    before = keyanim.evaluate(fc, t)
    override = _editor(space)
    with bpy.context.temp_override(**override):
        bpy.ops.ed.undo_push(message="before kinegraph")
        assert fc in list(bpy.context.editable_fcurves)
        assert bpy.ops.keyanim.apply_kinegraph(kind="EASE_OUT", shape="SINE") == {"FINISHED"}
        # The undo step a menu click pushes. (Calling with undo=True crashes the bpy 5.0.1 wheel headless for
        # any REGISTER+UNDO operator with properties, KeyAnim's or not: the redo HUD needs a real window.)
        bpy.ops.ed.undo_push(message="Apply Kinegraph")
    got = keyanim.evaluate(fc, t)
    inside = t <= 21
    assert np.abs(got[inside] - _expected(kg, "EASE_OUT", t[inside], shape="SINE")).max() < 1e-6
    assert np.array_equal(got[~inside], before[~inside])
    with bpy.context.temp_override(window=override["window"]):
        bpy.ops.ed.undo()
    obj = bpy.data.objects["Ball"]
    assert keys.read_keys(_fcurve(keyanim, obj)).to_dict() == original
    assert len(obj.animation_data.action.keyanim_kinegraphs) == 0


def test_slots_of_one_action_are_separate(keyanim, clean_scene) -> None:
    """Two objects animated by one layered action (4.4+): a kinegraph on one slot leaves the other alone."""
    compat = importlib.import_module(f"{MODULE}.keyanim_addon.blender.compat")
    if not compat.LAYERED_ACTIONS:
        pytest.skip("Blender 4.3 actions have no slots")
    a = _keyed_object("SlotA")
    action = a.animation_data.action
    b = bpy.data.objects.new("SlotB", None)
    bpy.context.scene.collection.objects.link(b)
    b.animation_data_create()
    b.animation_data.action = action
    b.animation_data.action_slot = action.slots.new(id_type="OBJECT", name="SlotB")
    for f, v in zip(FRAMES, VALUES[::-1]):
        b.location[0] = v
        b.keyframe_insert("location", index=0, frame=float(f))
    fb = _fcurve(keyanim, b)
    t = _samples()
    before_b = keyanim.evaluate(fb, t)
    assert bpy.ops.keyanim.apply_kinegraph(object="SlotA", data_path="location", index=0, kind="HOLD") == {"FINISHED"}
    assert np.array_equal(keyanim.evaluate(fb, t), before_b)
    assert bpy.ops.keyanim.apply_kinegraph(object="SlotB", data_path="location", index=0, kind="LINEAR") == {"FINISHED"}
    names = sorted(s.slot for s in action.keyanim_kinegraphs)
    assert names == sorted({a.animation_data.action_slot.identifier, b.animation_data.action_slot.identifier})
    assert bpy.ops.keyanim.remove_kinegraph(object="SlotB", data_path="location", index=0) == {"FINISHED"}
    assert np.array_equal(keyanim.evaluate(fb, t), before_b)
    assert len(action.keyanim_kinegraphs) == 1


def test_selected_keys_of_a_selected_and_an_unselected_object(keyanim, clean_scene, kg) -> None:
    """Selected keys of two objects, one selected (owner and slot read from it, `context_players`) and one not (its
    slot found by walking its action): each F-curve gets the kinegraph under its own slot's stack, and remove brings
    both back bit for bit. On 4.4+ the two share one layered action, a slot each; on 4.3 each has its own action.
    Measured: eased values within 1.7e-6 of the core's on both (Blender's float32 SINE easing over values up to 3)."""
    compat = _mod("keyanim_addon.blender.compat")
    keys = _mod("keyanim_addon.blender.keys")
    ops = _mod("operators.kinegraph")
    stack_mod = _mod("keyanim_addon.blender.kinegraph")
    a = _keyed_object("Picked")
    b = bpy.data.objects.new("Other", None)
    bpy.context.scene.collection.objects.link(b)
    if compat.LAYERED_ACTIONS:
        b.animation_data_create()
        b.animation_data.action = a.animation_data.action
        b.animation_data.action_slot = a.animation_data.action.slots.new(id_type="OBJECT", name="Other")
    for f, v in zip(FRAMES, VALUES):
        b.location[0] = v
        b.keyframe_insert("location", index=0, frame=float(f))
    for o in bpy.context.scene.objects:
        o.select_set(o == a)
    bpy.context.view_layer.objects.active = a
    fa, fb = _fcurve(keyanim, a), _fcurve(keyanim, b)
    players = ops.context_players(bpy.context)
    assert players[fa.as_pointer()][0] == a and fb.as_pointer() not in players
    originals = [keys.read_keys(fc).to_dict() for fc in (fa, fb)]
    for fc in (fa, fb):
        fc.keyframe_points.foreach_set("select_control_point", np.ones(len(FRAMES), dtype=bool))
    with bpy.context.temp_override(editable_fcurves=[fa, fb]):
        assert bpy.ops.keyanim.apply_kinegraph(kind="EASE_IN_OUT", shape="SINE") == {"FINISHED"}
    t = _samples()
    want = _expected(kg, "EASE_IN_OUT", t, shape="SINE")
    for obj, fc in ((a, fa), (b, fb)):
        assert np.abs(keyanim.evaluate(fc, t) - want).max() < 5e-6
        key = stack_mod.stack_key(compat.slot_fcurves(obj)[1], "location", 0)
        assert obj.animation_data.action.keyanim_kinegraphs.get(key) is not None
    assert len({(o.animation_data.action.name, s.name) for o in (a, b)
                for s in o.animation_data.action.keyanim_kinegraphs}) == 2
    with bpy.context.temp_override(editable_fcurves=[fa, fb]):
        assert bpy.ops.keyanim.remove_kinegraph() == {"FINISHED"}
    assert [keys.read_keys(fc).to_dict() for fc in (fa, fb)] == originals
    assert not any(len(o.animation_data.action.keyanim_kinegraphs) for o in (a, b))


def test_players_read_the_selection_only_when_the_active_object_does_not_play_every_curve(keyanim,
                                                                                        clean_scene) -> None:
    """`context_players` with the F-curves wanted: the active object's own F-curves are found without reading
    `selected_objects` (which Blender builds by a walk over the view layer's objects), and an F-curve of another
    selected object still reads it and gets that object and its slot; without `wanted`, both as before."""
    compat = _mod("keyanim_addon.blender.compat")
    ops = _mod("operators.kinegraph")
    a, b = _keyed_object("Active"), _keyed_object("Picked")
    fa, fb = _fcurve(keyanim, a), _fcurve(keyanim, b)
    reads = []

    class Context:
        active_object = a

        @property
        def selected_objects(self) -> list:
            reads.append(True)
            return [a, b]

    players = ops.context_players(Context(), {fa.as_pointer()})
    assert reads == [] and players[fa.as_pointer()] == (a, compat.slot_fcurves(a)[1])
    assert fb.as_pointer() not in players
    players = ops.context_players(Context(), {fa.as_pointer(), fb.as_pointer()})
    assert reads == [True] and players[fb.as_pointer()] == (b, compat.slot_fcurves(b)[1])
    assert players[fa.as_pointer()][0] == a
    assert ops.context_players(Context())[fb.as_pointer()][0] == b and reads == [True, True]


def test_old_format_backup_still_restores_bit_for_bit(keyanim, clean_scene) -> None:
    """Backups are float32/int32 ID property arrays now; a file from before (lists of doubles, raw enums) must
    still regenerate the same keys and restore the original keys exactly."""
    keys = _mod("keyanim_addon.blender.keys")
    obj = _keyed_object("OldFile")
    fc = _fcurve(keyanim, obj)
    fc.keyframe_points[2].handle_left_type = "VECTOR"  # a non-default field, to see it come back
    fc.update()
    original = keys.read_keys(fc).to_dict()
    _apply(obj, "EASE_IN_OUT", shape="DURATION", ease_in_frames=2.0, ease_out_frames=3.0)
    applied = keys.read_keys(fc).to_dict()
    store = obj.animation_data.action[keys.BACKUP_PROP]
    name = obj.animation_data.action.keyanim_kinegraphs[0].name
    assert store[name]["co"].typecode == "f" and store[name]["interpolation"].typecode == "i"
    store[name] = original  # the old format: what KeyData.to_dict wrote
    assert store[name]["co"].typecode == "d"
    _apply(obj, "EASE_IN_OUT", shape="DURATION", ease_in_frames=2.0, ease_out_frames=3.0)
    assert keys.read_keys(fc).to_dict() == applied
    assert bpy.ops.keyanim.remove_kinegraph(object="OldFile", data_path="location", index=0) == {"FINISHED"}
    assert keys.read_keys(fc).to_dict() == original


def test_many_fcurves_in_one_call_equal_one_by_one(keyanim, clean_scene) -> None:
    """The operator composes all its F-curves at once (one core call per distinct recipe): the three channels
    of location in one call get bit for bit the keys of three separate calls, and come back exactly."""
    keys = _mod("keyanim_addon.blender.keys")
    objs = []
    for name in ("Together", "Apart"):
        obj = bpy.data.objects.new(name, None)
        bpy.context.scene.collection.objects.link(obj)
        for c in range(3):
            for f, v in zip(FRAMES + 2 * c, np.roll(VALUES, c) * (c + 1)):
                obj.location[c] = v
                obj.keyframe_insert("location", index=c, frame=float(f))
        objs.append(obj)
    original = [keys.read_keys(_fcurve(keyanim, objs[0], index=c)).to_dict() for c in range(3)]
    kw = dict(kind="EASE_IN_OUT", shape="DURATION", ease_in_frames=1.5, ease_out_frames=2.5)
    assert bpy.ops.keyanim.apply_kinegraph(object="Together", data_path="location", index=-1, **kw) == {"FINISHED"}
    for c in range(3):
        assert bpy.ops.keyanim.apply_kinegraph(object="Apart", data_path="location", index=c, **kw) == {"FINISHED"}
    for c in range(3):
        together = keys.read_keys(_fcurve(keyanim, objs[0], index=c)).to_dict()
        assert together == keys.read_keys(_fcurve(keyanim, objs[1], index=c)).to_dict()
        assert len(together["co"]) > len(original[c]["co"])  # the durations inserted keys
    assert bpy.ops.keyanim.remove_kinegraph(object="Together", data_path="location", index=-1) == {"FINISHED"}
    assert [keys.read_keys(_fcurve(keyanim, objs[0], index=c)).to_dict() for c in range(3)] == original


@pytest.mark.parametrize("stored", ["arrays", "lists"])
def test_backup_read_is_a_copy(keyanim, clean_scene, stored: str) -> None:
    """KeyData read from a backup must not be a view of the ID property (reading by the buffer protocol):
    the backup is deleted right after a restore, and other features keep what they read."""
    keys = _mod("keyanim_addon.blender.keys")
    obj = _keyed_object("Probe")
    fc = _fcurve(keyanim, obj)
    action = obj.animation_data.action
    want = keys.read_keys(fc).to_dict()
    if stored == "arrays":
        keys.backup_keys(fc, action, "probe")
    else:
        action[keys.BACKUP_PROP] = {"probe": want}
    entry = action[keys.BACKUP_PROP]["probe"]
    got = keys.KeyData.from_dict(entry)
    raw = keys.KeyData.from_dict_raw(entry)
    entry["co"][0], entry["interpolation"][0], entry["back"][0] = 99.0, 5, 9.0  # edit the stored arrays in place
    assert got.to_dict() == want and raw.to_dict() == want


@pytest.mark.parametrize("kind, kw, fields", [
    ("EASE_IN_OUT", {"shape": "SINE"}, ["shape"]),
    ("SPLINE", {"slopes": "AUTO", "tension": 0.2}, ["slopes", "tension"]),
    ("JUMP", {"jump_at": 0.3}, ["jump_at"]),
    ("SKETCHED", {"sketch": SKETCH, "tolerance": 1e-5}, ["tolerance"]),
    ("HOLD", {}, []),
])
def test_stack_panel_shows_the_recipe_kinds_own_fields(keyanim, clean_scene, kind, kw, fields) -> None:
    ui_kinegraph = importlib.import_module(f"{MODULE}.keyanim_addon.ui.kinegraph")
    obj = _keyed_object()
    assert _apply(obj, kind, **kw) == {"FINISHED"}
    layout = Layout()
    ui_kinegraph.draw_stack(layout, SimpleNamespace(active_editable_fcurve=_fcurve(keyanim, obj)))
    (recipes,) = layout.of("template_list")
    shown = layout.drawn[layout.drawn.index(recipes) + 1:]              # after the recipe list
    assert [item.name for item in shown if item.name] == ["kind", *fields, "frame_start", "frame_end"]


def test_stack_lists_an_unbounded_recipe_as_all_keys(keyanim) -> None:
    ui_kinegraph = importlib.import_module(f"{MODULE}.keyanim_addon.ui.kinegraph")
    whole = importlib.import_module(f"{MODULE}.keyanim_addon.blender.kinegraph").WHOLE_RANGE
    assert ui_kinegraph.range_label(-whole, whole) == "all keys"
    assert ui_kinegraph.range_label(1.0, 120.0) == "1–120"
    assert ui_kinegraph.range_label(-whole, 40.0) == f"{-whole:g}–40"


def test_durations_without_frames_ease_a_third_of_the_shortest_segment(keyanim, clean_scene, kg) -> None:
    """Shape Durations with no ease frames given used 0/0 (a straight line with extra keys); now each ease lasts a
    third of the shortest selected segment (7 frames here: 41-48), which the redo panel then shows."""
    obj = _keyed_object()
    assert _apply(obj, "EASE_IN_OUT", shape="DURATION") == {"FINISHED"}
    fc = _fcurve(keyanim, obj)
    t = _samples()
    third = 7.0 / 3.0
    want = _expected(kg, "EASE_IN_OUT", t, shape="DURATION", ease_in_frames=third, ease_out_frames=third)
    linear = _expected(kg, "LINEAR", t)
    err = np.abs(keyanim.evaluate(fc, t) - want).max() / RANGE
    print(f"Durations with default frames: max |evaluate - core| = {err:.2e} of the value range")
    assert err <= 1e-5                              # measured on bpy 5.0.1: 5.6e-7
    assert np.abs(want - linear).max() / RANGE > 0.01   # the eases do show (0/0 frames gave the linear values)
    assert len(fc.keyframe_points) > len(FRAMES)


@pytest.mark.parametrize("shape", ["QUADRATIC", "SINE", "CUBIC"])
def test_ease_frames_with_another_shape_are_refused(keyanim, clean_scene, shape) -> None:
    """Ease frames apply to shape Durations only: given with another shape (they used to be ignored), the
    operator refuses with a message that names both, and the keys stay as they were."""
    obj = _keyed_object()
    before = [tuple(k.co) for k in _fcurve(keyanim, obj).keyframe_points]
    with pytest.raises(RuntimeError) as err:
        _apply(obj, "EASE_IN", shape=shape, ease_in_frames=4.0)
    assert "ease_in_frames apply to shape Durations only" in str(err.value)
    assert [tuple(k.co) for k in _fcurve(keyanim, obj).keyframe_points] == before


def test_panel_passes_ease_frames_only_with_durations(clean_scene, keyanim) -> None:
    """The Kinegraph panel's Apply button carries the ease frames only when the shape uses them (else the operator
    would refuse the mix)."""
    panel_mod = _mod("keyanim_addon.ui.kinegraph")
    settings = clean_scene.keyanim.kinegraph
    for shape, carries in (("SINE", False), ("DURATION", True)):
        settings.shape = shape
        layout = Layout()
        panel_mod.KEYANIM_PT_kinegraph.draw(SimpleNamespace(layout=layout),
                                            SimpleNamespace(scene=clean_scene, active_editable_fcurve=None))
        (op,) = layout.buttons("keyanim.apply_kinegraph")
        assert ("ease_in_frames" in op.props) is carries and op.props["shape"] == shape


def test_preview_is_drawn_on_first_panel_draw_and_hidden_from_pickers(keyanim, clean_scene, kg) -> None:
    """The preview was blank until Refresh was pressed (e.g. after opening a file): the panel's first draw
    schedules it (a panel may not add images while drawing); the image is hidden from the pickers by a leading
    dot, and one of the old name (an older file) is reused and renamed."""
    ui_kg = _mod("keyanim_addon.ui.kinegraph")
    for image in [i for i in bpy.data.images if "Kinegraph Preview" in i.name]:
        bpy.data.images.remove(image)
    context = SimpleNamespace(scene=clean_scene, active_editable_fcurve=None)
    layout = Layout()
    ui_kg.KEYANIM_PT_kinegraph.draw(SimpleNamespace(layout=layout), context)
    assert not layout.of("template_icon")
    assert bpy.app.timers.is_registered(ui_kg.draw_missing_preview)
    bpy.app.timers.unregister(ui_kg.draw_missing_preview)
    ui_kg.draw_missing_preview()                                     # what the timer runs
    assert [i.name for i in bpy.data.images if "Kinegraph Preview" in i.name] == [".KeyAnim Kinegraph Preview"]
    layout = Layout()
    ui_kg.KEYANIM_PT_kinegraph.draw(SimpleNamespace(layout=layout), context)
    assert len(layout.of("template_icon")) == 1 and not bpy.app.timers.is_registered(ui_kg.draw_missing_preview)
    old = bpy.data.images[".KeyAnim Kinegraph Preview"]
    old.name = "KeyAnim Kinegraph Preview"                            # as saved by an older version
    assert ui_kg.preview_image() == old
    assert bpy.ops.keyanim.kinegraph_preview() == {"FINISHED"}
    assert [i.name for i in bpy.data.images if "Kinegraph Preview" in i.name] == [".KeyAnim Kinegraph Preview"]

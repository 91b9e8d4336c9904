"""KeyAnim Taper, Twist and Bend modifiers, evaluated by Blender (depsgraph, to_mesh), against core.barr
and against Blender's own Simple Deform; bad input leaves the scene unchanged."""

from __future__ import annotations

import math
import sys

import bpy
import numpy as np
import pytest

from .conftest import MODULE, point_object
from .layout_stub import Layout

CURVED = "0,0.1; 0.3,0.9; 0.6,0.4; 1,1.2"
LOWER, UPPER = -0.9, 1.1
PARAMS = {"TAPER": {"slope": 0.45}, "TWIST": {"rate": 1.3}, "BEND": {"curvature": 0.9, "center": 0.3}}


def _input_path(modifier, name: str) -> str:
    """The object data path of a deformer input (blender.nodetree.input_path, where every KeyAnim modifier's lives)."""
    return sys.modules[MODULE + ".keyanim_addon.blender.nodetree"].input_path(modifier, name)


def _input_value(modifier, name: str):
    """A deformer input's value, read through blender.nodetree (ID property before 5.2, RNA on 5.2)."""
    return sys.modules[MODULE + ".keyanim_addon.blender.nodetree"].input_value(modifier, name)


def _set_input(modifier, name: str, value) -> None:
    """Write a deformer input through blender.nodetree."""
    sys.modules[MODULE + ".keyanim_addon.blender.nodetree"].set_input_value(modifier, name, value)


def _modules():
    """The installed extension's core.barr and blender.nodes_barr."""
    return (sys.modules[MODULE + ".keyanim_addon.core.deform.barr"], sys.modules[MODULE + ".keyanim_addon.blender.deform.barr"])


def box_points(obj_name: str = "Box") -> bpy.types.Object:
    """A vertex lattice over -1.5..1.5 x -2..2 x -2.5..2.5: points inside and outside -0.9..1.1 on each axis."""
    axes = [np.linspace(-1.5, 1.5, 9), np.linspace(-2.0, 2.0, 13), np.linspace(-2.5, 2.5, 17)]
    return point_object(obj_name, np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3))


def rest(obj: bpy.types.Object) -> np.ndarray:
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def evaluated(obj: bpy.types.Object) -> np.ndarray:
    """Vertex positions after the modifier stack, as Blender evaluates them."""
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    ev = obj.evaluated_get(dg)
    mesh = ev.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    return co.reshape(-1, 3)


def size(pts: np.ndarray) -> float:
    return float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))


def core_profile(tree):
    """f_w exactly as Blender evaluates the group's Profile curve."""
    _, nb = _modules()
    return lambda w: np.array(nb.evaluate_profile(tree, w.ravel())).reshape(w.shape)


def core_deform(kind: str, pts: np.ndarray, **kwargs) -> np.ndarray:
    barr, _ = _modules()
    return {"TAPER": barr.taper, "TWIST": barr.twist, "BEND": barr.bend}[kind](pts, **kwargs)


@pytest.mark.parametrize("profile", ["", CURVED], ids=["linear", "curved"])
@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
@pytest.mark.parametrize("kind", ["TAPER", "TWIST", "BEND"])
def test_modifier_equals_core_in_and_outside_the_bounds(clean_scene, kind: str, axis: str, profile: str) -> None:
    obj = box_points()
    p = rest(obj)
    assert bpy.ops.keyanim.add_deformer(type=kind, object=obj.name, axis=axis, factor=0.8, fit_bounds=False,
                                        lower=LOWER, upper=UPPER, profile=profile, **PARAMS[kind]) == {"FINISHED"}
    mod = obj.modifiers[-1]
    assert mod.node_group.name.startswith(f"KeyAnim {kind.title()}")
    got = evaluated(obj)
    want = core_deform(kind, p, factor=0.8, lower=LOWER, upper=UPPER, axis=axis,
                       profile=core_profile(mod.node_group) if profile else None, **PARAMS[kind])
    t = p[:, "XYZ".index(axis)]
    assert (t < LOWER).sum() > 100 and (t > UPPER).sum() > 100  # both outside parts are checked
    assert np.abs(want - p).max() > 0.3  # a real deformation
    err = np.abs(got - want).max() / size(p)
    assert err <= 1e-5, err  # measured 1.3e-8 .. 1.3e-7 of the size (float32)


def test_profile_identity_curve_equals_linear_profile(clean_scene) -> None:
    obj = box_points()
    bpy.ops.keyanim.add_deformer(type="TWIST", object=obj.name, fit_bounds=False, lower=LOWER, upper=UPPER,
                                 rate=1.1, profile="0,0; 1,1")
    with_profile = evaluated(obj)
    obj.modifiers.clear()
    bpy.ops.keyanim.add_deformer(type="TWIST", object=obj.name, fit_bounds=False, lower=LOWER, upper=UPPER,
                                 rate=1.1)
    assert np.abs(with_profile - evaluated(obj)).max() < 1e-5


def test_strength_from_vertex_group_and_falloff(clean_scene) -> None:
    obj = box_points()
    p = rest(obj)
    weights = 0.5 + 0.5 * np.sin(p[:, 0] * 2.0) * np.cos(p[:, 1])
    group = obj.vertex_groups.new(name="Soft")
    for index, weight in enumerate(weights):
        group.add([index], float(weight), "REPLACE")
    bpy.ops.keyanim.add_deformer(type="BEND", object=obj.name, fit_bounds=False, lower=LOWER, upper=UPPER,
                                 curvature=0.8, strength_attribute="Soft", falloff=0.6)
    want = core_deform("BEND", p, curvature=0.8, lower=LOWER, upper=UPPER, axis="Y", strength=weights,
                       falloff=0.6)
    err = np.abs(evaluated(obj) - want).max() / size(p)
    assert err <= 1e-5, err
    faded = np.abs(p[:, 1] - np.clip(p[:, 1], LOWER, UPPER)) >= 0.6
    assert faded.sum() > 100 and np.abs(evaluated(obj)[faded] - p[faded]).max() < 1e-6


def test_origin_object_gives_the_frame(clean_scene) -> None:
    obj = box_points()
    obj.location = (0.3, -0.2, 0.5)
    origin = bpy.data.objects.new("Frame", None)
    bpy.context.scene.collection.objects.link(origin)
    origin.location = (0.5, 0.2, -0.4)
    origin.rotation_euler = (0.3, -0.5, 0.8)
    origin.scale = (1.2, 0.9, 1.1)
    bpy.context.view_layer.update()
    bpy.ops.keyanim.add_deformer(type="TWIST", object=obj.name, origin="Frame", fit_bounds=False,
                                 lower=LOWER, upper=UPPER, rate=0.9)
    rel = np.array(origin.matrix_world.inverted() @ obj.matrix_world)
    p = rest(obj)
    local = p @ rel[:3, :3].T + rel[:3, 3]
    q = core_deform("TWIST", local, rate=0.9, lower=LOWER, upper=UPPER)
    back = np.linalg.inv(rel)
    want = q @ back[:3, :3].T + back[:3, 3]
    err = np.abs(evaluated(obj) - want).max() / size(p)
    assert err <= 1e-5, err


def test_fit_bounds_and_keyed_factor_as_time_factor(clean_scene) -> None:
    barr, nb = _modules()
    obj = box_points()
    p = rest(obj)
    bpy.ops.keyanim.add_deformer(type="TAPER", object=obj.name, slope=0.3)
    mod = obj.modifiers[-1]
    assert _input_value(mod, "Lower") == pytest.approx(-2.5)
    assert _input_value(mod, "Upper") == pytest.approx(2.5)
    path = _input_path(mod, "Factor")
    for frame, value in ((1, 0.0), (21, 1.0)):
        _set_input(mod, "Factor", value)
        obj.keyframe_insert(path, frame=frame)
    bpy.context.scene.frame_set(8)
    f_t = _input_value(mod, "Factor")
    assert 0.05 < f_t < 0.95
    want = barr.taper(p, slope=0.3, factor=f_t, lower=-2.5, upper=2.5)
    assert np.abs(evaluated(obj) - want).max() / size(p) <= 1e-5


def test_bend_with_zero_factor_is_the_identity(clean_scene) -> None:
    obj = box_points()
    p = rest(obj)
    bpy.ops.keyanim.add_deformer(type="BEND", object=obj.name, factor=0.0, curvature=1.0)
    got = evaluated(obj)
    assert np.all(np.isfinite(got)) and np.array_equal(got, p.astype(np.float32))


@pytest.mark.parametrize("k", [1e-4, 1e-2, -3.0])
def test_bend_keeps_precision_for_small_and_large_curvature(clean_scene, k: float) -> None:
    obj = box_points()
    p = rest(obj)
    bpy.ops.keyanim.add_deformer(type="BEND", object=obj.name, fit_bounds=False, lower=LOWER, upper=UPPER,
                                 curvature=k, center=0.2)
    want = core_deform("BEND", p, curvature=k, center=0.2, lower=LOWER, upper=UPPER)
    err = np.abs(evaluated(obj) - want).max() / size(p)
    assert err <= 1e-6, err  # measured 2e-8..1e-7; the course's 1/k form in float32 gives 8.6e-6 at k = 1e-4


def test_profile_panel_polls_for_the_active_keyanim_modifier(clean_scene) -> None:
    obj = box_points()
    panel = bpy.types.KEYANIM_PT_deformer_profile
    obj.modifiers.new("Plain", "SUBSURF")
    obj.modifiers.active = obj.modifiers["Plain"]
    assert not panel.poll(bpy.context)
    bpy.ops.keyanim.add_deformer(type="TAPER", object=obj.name)
    assert obj.modifiers.active.name.startswith("KeyAnim Taper") and panel.poll(bpy.context)


def test_profile_panel_draws_the_curve_under_labels_that_fit(clean_scene) -> None:
    """The Modifiers-tab profile panel: the group's Profile curve widget, and labels short enough for a
    Properties editor of normal width (the old single line was cut off)."""
    from types import SimpleNamespace

    obj = box_points()
    bpy.ops.keyanim.add_deformer(type="BEND", object=obj.name)
    layout = Layout()
    bpy.types.KEYANIM_PT_deformer_profile.draw(SimpleNamespace(layout=layout), SimpleNamespace(object=obj))
    nodes_barr = _modules()[1]
    curves = [item.args for item in layout.of("template_curve_mapping")]
    assert curves == [(nodes_barr.profile_node(obj.modifiers[-1].node_group), "mapping")]
    labels = layout.labels()
    assert labels and max(len(text) for text in labels) <= 52


@pytest.mark.parametrize("limits", [(0.0, 1.0), (0.2, 0.7)])
@pytest.mark.parametrize("kind", ["TWIST", "BEND", "TAPER"])
def test_agrees_with_simple_deform(clean_scene, kind: str, limits: tuple[float, float]) -> None:
    """Simple Deform: twist/taper along Z, bend (deform axis Z) along X toward Y about the origin, y0 = 0."""
    obj = box_points()
    p = rest(obj)
    sd = obj.modifiers.new("SD", "SIMPLE_DEFORM")
    sd.deform_method = kind
    sd.deform_axis = "Z"
    sd.limits = limits
    amount = 0.7
    if kind == "TAPER":
        sd.factor = amount
    else:
        sd.angle = amount
    reference = evaluated(obj)
    obj.modifiers.remove(sd)
    axis = "X" if kind == "BEND" else "Z"
    column = p[:, "XYZ".index(axis)]
    lo = column.min() + (column.max() - column.min()) * limits[0]
    up = column.min() + (column.max() - column.min()) * limits[1]
    per_unit = amount / (up - lo)
    param = {"TAPER": {"slope": per_unit}, "TWIST": {"rate": per_unit}, "BEND": {"curvature": per_unit}}[kind]
    bpy.ops.keyanim.add_deformer(type=kind, object=obj.name, axis=axis, fit_bounds=False, lower=lo, upper=up,
                                 **param)
    assert np.abs(reference - p).max() > 0.3
    err = np.abs(evaluated(obj) - reference).max() / size(p)
    assert err <= 1e-5, err  # measured 1.7e-8 .. 3.4e-8 of the size


def test_curve_object_is_deformed_like_its_points(clean_scene) -> None:
    curve = bpy.data.curves.new("Wire", "CURVE")
    spline = curve.splines.new("POLY")
    pts = np.column_stack([np.linspace(-1, 1, 21) * 0.5, np.linspace(-2, 2, 21), np.sin(np.linspace(0, 3, 21))])
    spline.points.add(len(pts) - 1)
    for point, co in zip(spline.points, pts):
        point.co = (*co, 1.0)
    obj = bpy.data.objects.new("Wire", curve)
    bpy.context.scene.collection.objects.link(obj)
    assert bpy.ops.keyanim.add_deformer(type="BEND", object="Wire", fit_bounds=False, lower=-1.0, upper=1.0,
                                        curvature=1.2) == {"FINISHED"}
    got = evaluated(obj)
    want = core_deform("BEND", pts, curvature=1.2, lower=-1.0, upper=1.0)
    assert got.shape == want.shape
    assert np.abs(got - want).max() / size(pts) <= 1e-5


def _conversion(name: str, node: str) -> bpy.types.NodeTree:
    """A NODES group with one conversion node (Mesh to Points, Points to Vertices)."""
    tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
    tree.is_modifier = True
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    inp, conv, out = tree.nodes.new("NodeGroupInput"), tree.nodes.new(node), tree.nodes.new("NodeGroupOutput")
    tree.links.new(inp.outputs[0], conv.inputs[0])
    tree.links.new(conv.outputs[0], out.inputs[0])
    return tree


def test_point_cloud_geometry_is_deformed(clean_scene) -> None:
    """Mesh to Points, the KeyAnim Twist on the point cloud, Points to Vertices to read it back."""
    obj = box_points()
    p = rest(obj)
    obj.modifiers.new("To Points", "NODES").node_group = _conversion("To Points", "GeometryNodeMeshToPoints")
    bpy.ops.keyanim.add_deformer(type="TWIST", object=obj.name, fit_bounds=False, lower=LOWER, upper=UPPER,
                                 rate=1.2)
    obj.modifiers.new("To Vertices", "NODES").node_group = _conversion("To Vertices",
                                                                      "GeometryNodePointsToVertices")
    got = evaluated(obj)
    want = core_deform("TWIST", p, rate=1.2, lower=LOWER, upper=UPPER)
    assert got.shape == want.shape
    assert np.abs(got - want).max() / size(p) <= 1e-5


@pytest.mark.parametrize("kind", ["TAPER", "TWIST", "BEND"])
def test_a_mesh_gets_no_note_in_the_modifier_panel(clean_scene, kind: str) -> None:
    """The Bézier-handle nodes see only the curve component: fed the mesh they noted "Input geometry
    has unsupported type: Mesh" on every deformer (4.3, 4.5 and 5.0.1 alike)."""
    obj = box_points()
    bpy.ops.keyanim.add_deformer(type=kind, object=obj.name)
    evaluated(obj)
    assert [(w.type, w.message) for w in obj.modifiers[-1].node_warnings] == []


def test_hair_curves_object_is_deformed(clean_scene) -> None:
    curves = bpy.data.hair_curves.new("Hair")
    curves.add_curves([12] * 6)
    rng = np.random.default_rng(3)
    pts = rng.uniform(-2.0, 2.0, size=(72, 3))
    curves.position_data.foreach_set("vector", pts.ravel())
    obj = bpy.data.objects.new("Hair", curves)
    bpy.context.scene.collection.objects.link(obj)
    assert bpy.ops.keyanim.add_deformer(type="TAPER", object="Hair", fit_bounds=False, lower=LOWER,
                                        upper=UPPER, slope=0.4) == {"FINISHED"}
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    data = obj.evaluated_get(dg).data
    got = np.empty(len(data.points) * 3)
    data.position_data.foreach_get("vector", got)
    want = core_deform("TAPER", pts, slope=0.4, lower=LOWER, upper=UPPER)
    assert np.abs(got.reshape(-1, 3) - want).max() / size(pts) <= 1e-5


@pytest.mark.parametrize("kind", ["TAPER", "TWIST", "BEND"])
@pytest.mark.parametrize("use_profile", [False, True])
def test_bounds_typed_into_the_modifier_wrong_way_round_stay_finite(clean_scene, kind: str,
                                                                    use_profile: bool) -> None:
    _, nb = _modules()
    obj = box_points()
    mod = keyanim_add(obj, kind)
    for lower, upper in ((1.0, 1.0), (2.0, -1.0)):
        nb.set_inputs(mod, lower=lower, upper=upper, use_profile=use_profile, falloff=0.3)
        assert np.all(np.isfinite(evaluated(obj)))


def _control_points(obj: bpy.types.Object, source: str) -> np.ndarray:
    """Evaluated Bézier control points ("Position") or handles ("Left"/"Right"), stored as an attribute and
    read back through a mesh (Set Position on a Bézier curve moves its handles, so it cannot read them)."""
    tree = bpy.data.node_groups.new("Read " + source, "GeometryNodeTree")
    tree.is_modifier = True
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = tree.nodes, tree.links
    inp, out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    value = (nodes.new("GeometryNodeInputPosition").outputs[0] if source == "Position" else
             nodes.new("GeometryNodeInputCurveHandlePositions").outputs[source])
    store = nodes.new("GeometryNodeStoreNamedAttribute")
    store.data_type, store.domain = "FLOAT_VECTOR", "POINT"
    store.inputs["Name"].default_value = "keyanim_read"
    poly = nodes.new("GeometryNodeCurveSplineType")
    poly.spline_type = "POLY"
    mesh = nodes.new("GeometryNodeCurveToMesh")
    links.new(inp.outputs[0], store.inputs["Geometry"])
    links.new(value, store.inputs["Value"])
    links.new(store.outputs[0], poly.inputs["Curve"])
    links.new(poly.outputs[0], mesh.inputs["Curve"])
    links.new(mesh.outputs[0], out.inputs[0])
    reader = obj.modifiers.new("Read", "NODES")
    reader.node_group = tree
    try:
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        ev = obj.evaluated_get(dg)
        me = ev.to_mesh()
        co = np.empty(len(me.vertices) * 3)
        me.attributes["keyanim_read"].data.foreach_get("vector", co)
        ev.to_mesh_clear()
        return co.reshape(-1, 3)
    finally:
        obj.modifiers.remove(reader)


@pytest.mark.parametrize("handle_type", ["FREE", "ALIGNED", "AUTO"])
def test_bezier_handles_are_deformed_like_points(clean_scene, handle_type: str) -> None:
    curve = bpy.data.curves.new("Path", "CURVE")
    spline = curve.splines.new("BEZIER")
    spline.bezier_points.add(6)
    rng = np.random.default_rng(5)
    co = np.column_stack([rng.uniform(-1, 1, 7), np.linspace(-2.0, 2.0, 7), rng.uniform(-1, 1, 7)])
    left, right = co + rng.uniform(-0.3, 0.3, (7, 3)), co + rng.uniform(-0.3, 0.3, (7, 3))
    for point, c, hl, hr in zip(spline.bezier_points, co, left, right):
        point.handle_left_type = point.handle_right_type = handle_type
        point.co, point.handle_left, point.handle_right = c, hl, hr
    left = np.array([p.handle_left[:] for p in spline.bezier_points])  # as Blender keeps them (aligned, auto)
    right = np.array([p.handle_right[:] for p in spline.bezier_points])
    obj = bpy.data.objects.new("Path", curve)
    bpy.context.scene.collection.objects.link(obj)
    keyanim_add(obj, "BEND", fit_bounds=False, lower=-1.0, upper=1.0, curvature=1.1, center=0.2)
    scale = size(np.concatenate([co, left, right]))
    for source, rest_points in (("Position", co), ("Left", left), ("Right", right)):
        want = core_deform("BEND", rest_points, curvature=1.1, center=0.2, lower=-1.0, upper=1.0)
        assert np.abs(want - rest_points).max() > 0.3
        err = np.abs(_control_points(obj, source) - want).max() / scale
        assert err <= 1e-5, (source, err)


def _counts() -> tuple[int, int]:
    return len(bpy.data.node_groups), sum(len(o.modifiers) for o in bpy.data.objects)


@pytest.mark.parametrize("setup,kwargs,reason", [
    ("box", dict(type="TAPER", fit_bounds=False, lower=1.0, upper=1.0), "lower bound"),
    ("box", dict(type="BEND", curvature=0.0), "curvature 0"),
    ("box", dict(type="TWIST", origin="Nowhere"), "no Origin object"),
    ("box", dict(type="TWIST", origin="Box"), "must not be the deformed object"),
    ("box", dict(type="TWIST", strength_attribute="Missing"), "no vertex group or attribute"),
    ("flat_origin", dict(type="TWIST", origin="Flat Frame"), "zero scale"),
    ("box", dict(type="TWIST", profile="0,0; 2,1"), "w in 0..1"),
    ("empty_mesh", dict(type="TWIST"), "empty geometry"),
    ("camera", dict(type="TWIST"), "cannot deform"),
    ("flat", dict(type="TWIST"), "no extent along Z"),
])
def test_bad_input_is_reported_and_changes_nothing(clean_scene, setup: str, kwargs: dict, reason: str) -> None:
    if setup == "box":
        name = box_points().name
    elif setup == "flat_origin":
        name = box_points().name
        frame = bpy.data.objects.new("Flat Frame", None)
        frame.scale = (1.0, 0.0, 1.0)
        bpy.context.scene.collection.objects.link(frame)
        bpy.context.view_layer.update()
    elif setup == "camera":
        cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
        bpy.context.scene.collection.objects.link(cam)
        name = cam.name
    else:
        mesh = bpy.data.meshes.new(setup)
        if setup == "flat":
            mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
        obj = bpy.data.objects.new(setup, mesh)
        bpy.context.scene.collection.objects.link(obj)
        name = obj.name
    before = _counts()
    with pytest.raises(RuntimeError, match=reason):
        bpy.ops.keyanim.add_deformer(object=name, **kwargs)
    assert _counts() == before


def test_listed_in_add_modifier_deform_menu(keyanim) -> None:
    funcs = getattr(bpy.types.OBJECT_MT_modifier_add_deform.draw, "_draw_funcs", [])
    assert any(f.__module__ == MODULE + ".keyanim_addon.ui.deform" for f in funcs)


def test_group_is_a_modifier_with_the_issue_inputs(clean_scene) -> None:
    _, nb = _modules()
    names = {kind: [i.name for i in nb.build_group(kind).interface.items_tree
                    if i.item_type == "SOCKET" and i.in_out == "INPUT"] for kind in nb.KINDS}
    common = {"Factor", "Lower", "Upper", "Origin", "Axis", "Use Profile", "Strength", "Falloff"}
    assert common <= set(names["TAPER"]) and "Slope" in names["TAPER"]
    assert common <= set(names["TWIST"]) and "Rate" in names["TWIST"]
    assert common | {"Curvature", "Center"} <= set(names["BEND"])
    assert all(g.is_modifier for g in bpy.data.node_groups if nb.KIND_PROPERTY in g)
    assert sum(nb.KIND_PROPERTY in g for g in bpy.data.node_groups) == 3
    assert math.isclose(nb.build_group("TWIST").interface.items_tree["Rate"].default_value, math.pi / 4,
                        rel_tol=1e-6)


@pytest.mark.parametrize("kind", ["TAPER", "TWIST", "BEND"])
def test_group_links_are_valid_on_this_version(clean_scene, kind: str) -> None:
    """Every link joins two available sockets (a socket renamed or hidden in some version would show here)."""
    _, nb = _modules()
    tree = nb.build_group(kind)
    links = list(tree.links) + list(nb.field_group(tree).links)
    assert len(links) > 40
    bad = [(link.from_node.name, link.from_socket.name, link.to_node.name, link.to_socket.name)
           for link in links if not (link.is_valid and link.from_socket.enabled and link.to_socket.enabled)]
    assert bad == []


def test_saved_file_plays_the_same_when_appended(clean_scene, tmp_path) -> None:
    """Only native data: the object appended back from the saved .blend evaluates to the same points."""
    _, nb = _modules()
    obj = box_points()
    mod = keyanim_add(obj, "BEND", curvature=0.8, profile=CURVED)
    path = _input_path(mod, "Factor")
    for frame, value in ((1, 0.2), (11, 1.0)):
        _set_input(mod, "Factor", value)
        obj.keyframe_insert(path, frame=frame)
    bpy.context.scene.frame_set(6)
    before = evaluated(obj)
    blend = tmp_path / "barr.blend"
    bpy.data.libraries.write(str(blend), {obj}, fake_user=False)
    bpy.data.objects.remove(obj)
    for tree in list(bpy.data.node_groups):
        bpy.data.node_groups.remove(tree)
    with bpy.data.libraries.load(str(blend)) as (source, target):
        target.objects = ["Box"]
    loaded = target.objects[0]
    bpy.context.scene.collection.objects.link(loaded)
    bpy.context.scene.frame_set(6)
    after = evaluated(loaded)
    assert loaded.modifiers[-1].node_group.library is None and len(bpy.data.node_groups) == 2  # with its inner
    assert np.abs(before - after).max() == 0.0
    assert np.abs(before - rest(loaded)).max() > 0.1


def keyanim_add(obj: bpy.types.Object, kind: str, **options) -> bpy.types.Modifier:
    assert bpy.ops.keyanim.add_deformer(type=kind, object=obj.name, **options) == {"FINISHED"}
    return obj.modifiers.active


def test_api_and_active_object_defaults(clean_scene, keyanim) -> None:
    barr, _ = _modules()
    obj = box_points()
    p = rest(obj)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.keyanim.add_deformer(type="TWIST", rate=0.5) == {"FINISHED"}  # the active object
    mod = keyanim.add_deformer(obj.name, "TAPER", slope=0.2, modifier_name="Second")
    assert [m.name for m in obj.modifiers] == ["KeyAnim Twist", "Second"] and mod.name == "Second"
    want = barr.taper(barr.twist(p, rate=0.5, lower=-2.5, upper=2.5), slope=0.2, lower=-2.5, upper=2.5)
    assert np.abs(evaluated(obj) - want).max() / size(p) <= 1e-5
    path = keyanim.deformer_input_path(mod, "Factor")
    assert path.startswith('modifiers["Second"]') and obj.path_resolve(path) == pytest.approx(1.0)

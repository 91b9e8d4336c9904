"""Builders of the geometry-node groups "KeyAnim Taper", "KeyAnim Twist" and "KeyAnim Bend".

Each group evaluates the same formulas as `core.barr`, in float32: the deform
coordinate t = P·axis, its clamp to Lower..Upper or the profile coordinate Lower + (Upper - Lower) f_w(w)
from the Float Curve node named "Profile", the deformation, a mix by Strength times the falloff weight,
all in the frame of the optional Origin object. Switches on single values keep unused branches lazy.
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Optional, Sequence

import bpy

from .. import compat
from ..nodetree import Builder, add_input, input_identifier, new_modifier_tree

TAPER, TWIST, BEND = "TAPER", "TWIST", "BEND"
KINDS: tuple[str, ...] = (TAPER, TWIST, BEND)
GROUP_NAMES: dict[str, str] = {TAPER: "KeyAnim Taper", TWIST: "KeyAnim Twist", BEND: "KeyAnim Bend"}
AXES: tuple[str, ...] = ("X", "Y", "Z")
DEFAULT_AXIS: dict[str, str] = {TAPER: "Z", TWIST: "Z", BEND: "Y"}
PROFILE_NODE = "Profile"
KIND_PROPERTY = "keyanim_deformer"

#: (name, default, description) of each kind's own parameters, after Factor.
PARAMETERS: dict[str, tuple[tuple[str, float, str], ...]] = {
    TAPER: (("Slope", 0.5, "Linear profile r = 1 + Factor·Slope·z (per unit along the axis)"),),
    TWIST: (("Rate", math.pi / 4, "Linear twist Θ = Factor·Rate·z (radians per unit along the axis)"),),
    BEND: (("Curvature", 0.5, "Curvature k = 1 / bend radius, scaled by Factor (0: no bend)"),
           ("Center", 0.0, "Centre of the bend y0 along the axis, where the bend angle is 0")),
}

_UNIT = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def axis_value(axis: str) -> int:
    """The modifier value of the Axis menu item X, Y or Z (its enum identifier: 0, 1, 2)."""
    if axis not in AXES:
        raise ValueError(f"axis must be one of {AXES}, got {axis!r}")
    return AXES.index(axis)


def _interface(tree: bpy.types.NodeTree, kind: str) -> None:
    """The group inputs, in the order the modifier panel shows them."""
    add_input(tree, "Factor", "NodeSocketFloat", 1.0,
              "Overall amount: key it with a kinegraph as the time factor f_t(t)", force_non_field=True)
    for name, default, description in PARAMETERS[kind]:
        add_input(tree, name, "NodeSocketFloat", default, description, force_non_field=True)
    add_input(tree, "Lower", "NodeSocketFloat", -1.0, "Lower bound along the axis (local units)",
              force_non_field=True, subtype="DISTANCE")
    add_input(tree, "Upper", "NodeSocketFloat", 1.0, "Upper bound along the axis (local units)",
              force_non_field=True, subtype="DISTANCE")
    add_input(tree, "Axis", "NodeSocketMenu", None,
              "Deform axis: taper and twist act along it, the bend bends along it toward the next axis")
    add_input(tree, "Origin", "NodeSocketObject", None, "Optional object whose frame the deformation uses")
    add_input(tree, "Use Profile", "NodeSocketBool", False,
              "Replace the linear profile by the Profile curve f_w(w) over w = 0..1 from Lower to Upper",
              force_non_field=True)
    add_input(tree, "Strength", "NodeSocketFloat", 1.0,
              "How much each point follows the deformation: a value, a vertex group or an attribute",
              subtype="FACTOR", min_value=0.0, max_value=1.0)
    add_input(tree, "Falloff", "NodeSocketFloat", 0.0,
              "Distance outside Lower..Upper over which the deformation fades out smoothly (0: no falloff)",
              force_non_field=True, subtype="DISTANCE", min_value=0.0)


def _axis_vector(b: Builder) -> bpy.types.NodeSocket:
    """The unit vector of the Axis menu (one Menu Switch: two switches on one menu input make it ambiguous)."""
    node = b.node("GeometryNodeMenuSwitch", data_type="VECTOR")
    items = node.enum_items
    items[0].name, items[1].name = AXES[0], AXES[1]
    items.new(AXES[2])
    for axis, unit in zip(AXES, _UNIT):
        compat.socket(node, axis).default_value = unit
    b.set(compat.socket(node, "Menu"), b.inp("Axis"))
    return compat.socket(node, "Output", out=True)


def _next_axis(b: Builder, along: bpy.types.NodeSocket) -> bpy.types.NodeSocket:
    """The cyclically next unit vector (the bend's toward axis c) of `along`: X→Y, Y→Z, Z→X."""
    xyz = _separate(b, along)
    return b.result("ShaderNodeCombineXYZ", "Vector", {"X": xyz[2], "Y": xyz[0], "Z": xyz[1]})


def _separate(b: Builder, vector: Any) -> tuple[bpy.types.NodeSocket, ...]:
    """The X, Y and Z outputs of a Separate XYZ node fed with `vector`."""
    node = b.node("ShaderNodeSeparateXYZ", {"Vector": vector})
    return tuple(compat.socket(node, axis, out=True) for axis in AXES)


def _origin_frame(b: Builder):
    """Origin's transform relative to the object, its inverse, and whether to skip it (unset, identity or singular)."""
    info = b.node("GeometryNodeObjectInfo", {"Object": b.inp("Origin")}, transform_space="RELATIVE")
    invert = b.node("FunctionNodeInvertMatrix", {"Matrix": compat.socket(info, "Transform", out=True)})
    inverse = compat.socket(invert, "Matrix", out=True)
    same = []
    for output, value in (("Location", (0.0, 0.0, 0.0)), ("Rotation", (0.0, 0.0, 0.0)), ("Scale", (1.0, 1.0, 1.0))):
        cmp = b.node("FunctionNodeCompare", data_type="VECTOR", operation="EQUAL", mode="ELEMENT")
        b.set(compat.socket(cmp, "A"), compat.socket(info, output, out=True))
        b.set(compat.socket(cmp, "B"), value)
        compat.socket(cmp, "Epsilon").default_value = 0.0
        same.append(compat.socket(cmp, "Result", out=True))
    trs = _boolean(b, "AND", same[0], same[1])
    trs = _boolean(b, "AND", trs, same[2])
    unset = b.node("FunctionNodeCompare", data_type="VECTOR", operation="EQUAL", mode="ELEMENT")
    # no Origin object: Object Info gives scale 0
    b.set(compat.socket(unset, "A"), compat.socket(info, "Scale", out=True))
    compat.socket(unset, "Epsilon").default_value = 0.0
    singular = _boolean(b, "NOT", compat.socket(invert, "Invertible", out=True))
    skip = _boolean(b, "OR", trs, compat.socket(unset, "Result", out=True))
    identity = _boolean(b, "OR", skip, singular)
    return compat.socket(info, "Transform", out=True), inverse, identity


def _boolean(b: Builder, operation: str, a: Any, c: Any = None) -> bpy.types.NodeSocket:
    """A Boolean Math node's result (NOT takes `a` only: 5.2 gives it one input)."""
    return b.result("FunctionNodeBooleanMath", "Boolean", {"Boolean": a, "Boolean_001": c}, operation=operation)


def _compare_float(b: Builder, a: Any, value: float) -> bpy.types.NodeSocket:
    """Whether the float `a` equals `value` exactly (a Compare node with epsilon 0)."""
    node = b.node("FunctionNodeCompare", {"A": a, "B": value, "Epsilon": 0.0}, data_type="FLOAT", operation="EQUAL")
    return compat.socket(node, "Result", out=True)


def _profile_coordinate(b: Builder, t: bpy.types.NodeSocket):
    """(clamp(t), coordinate the profile maps to): clamp(t) or Lower + (Upper - Lower) f_w(w)."""
    lo, up = b.inp("Lower"), b.inp("Upper")
    clamped = b.result("ShaderNodeClamp", "Result", {"Value": t, "Min": lo, "Max": up}, clamp_type="MINMAX")
    w = b.result("ShaderNodeMapRange", "Result",
                 {"Value": t, "From Min": lo, "From Max": up, "To Min": 0.0, "To Max": 1.0}, clamp=True)
    curve = b.node("ShaderNodeFloatCurve", {"Factor": 1.0, "Value": w}, name=PROFILE_NODE, label="Profile f_w(w)")
    mapping = curve.mapping
    mapping.use_clip = True
    mapping.extend = "EXTRAPOLATED"
    mapped = b.result("ShaderNodeMapRange", "Result", {"Value": compat.socket(curve, "Value", out=True),
                                                       "From Min": 0.0, "From Max": 1.0, "To Min": lo, "To Max": up},
                      clamp=False)
    return clamped, b.switch("FLOAT", b.inp("Use Profile"), clamped, mapped)


def _weight(b: Builder, t: bpy.types.NodeSocket, clamped: bpy.types.NodeSocket) -> bpy.types.NodeSocket:
    """Strength, times 1 - smoothstep(distance outside the bounds / Falloff) when Falloff > 0."""
    outside = b.math("ABSOLUTE", b.math("SUBTRACT", t, clamped))
    fade = b.result("ShaderNodeMapRange", "Result", {"Value": outside, "From Min": 0.0, "From Max": b.inp("Falloff"),
                                                     "To Min": 1.0, "To Max": 0.0}, interpolation_type="SMOOTHSTEP",
                    clamp=True)
    faded = b.math("MULTIPLY", b.inp("Strength"), fade)
    has_falloff = b.math("GREATER_THAN", b.inp("Falloff"), 0.0)
    return b.switch("FLOAT", has_falloff, b.inp("Strength"), faded)


def _taper(b: Builder, p, e, coord):
    """X = r x, Y = r y, Z = z: P * (r, r, r) with 1 on the axis, r = 1 + Factor·Slope·z'."""
    amount = b.math("MULTIPLY", b.inp("Factor"), b.inp("Slope"))
    r = b.math("MULTIPLY_ADD", coord, amount, 1.0)
    scale = b.vmath("MULTIPLY_ADD", e, b.math("SUBTRACT", 1.0, r), r)
    return b.vmath("MULTIPLY", p, scale)


def _twist(b: Builder, p, e, coord):
    """Rotation about the axis by Θ = Factor·Rate·z': (x, y) → (x cos Θ - y sin Θ, x sin Θ + y cos Θ).

    One branch per axis on separated components, picked by a lazy Index Switch: cheaper in geometry
    nodes than a Rotate Vector node or dot products (measured).
    """
    theta = b.math("MULTIPLY", coord, b.math("MULTIPLY", b.inp("Factor"), b.inp("Rate")))
    sin_t, cos_t = b.math("SINE", theta), b.math("COSINE", theta)

    def rotated(xyz, k: int) -> dict:
        i, j = (k + 1) % 3, (k + 2) % 3
        new_x = b.math("SUBTRACT", b.math("MULTIPLY", xyz[i], cos_t), b.math("MULTIPLY", xyz[j], sin_t))
        new_y = b.math("MULTIPLY_ADD", xyz[i], sin_t, b.math("MULTIPLY", xyz[j], cos_t))
        return {AXES[i]: new_x, AXES[j]: new_y, AXES[k]: xyz[k]}

    return _per_axis(b, e, p, rotated)


def _per_axis(b: Builder, e, p, components) -> bpy.types.NodeSocket:
    """A vector built for each axis k from P's components by `components(xyz, k)` ({"X"/"Y"/"Z": socket}),
    of which a lazy Index Switch on the axis evaluates only the branch in use."""
    xyz = _separate(b, p)
    switch = b.node("GeometryNodeIndexSwitch", data_type="VECTOR")
    switch.index_switch_items.new()
    index = b.vmath("DOT_PRODUCT", e, (0.0, 1.0, 2.0))
    b.set(compat.socket(switch, "Index"),
          b.result("FunctionNodeFloatToInt", "Integer", {"Float": index}, rounding_mode="ROUND"))
    for k in range(3):
        b.set(compat.socket(switch, str(k)), b.result("ShaderNodeCombineXYZ", "Vector", components(xyz, k)))
    return compat.socket(switch, "Output", out=True)


def _bend(b: Builder, p, along, toward, t, clamped, coord, k):
    """Barr's bend as offsets along b and c, without 1/k cancellation (see core.barr.bend):
    ΔY = (y0 - y') + sin Θ (1/k - z) - (1 - cos Θ) d, ΔZ = (1 - cos Θ)(1/k - z) + sin Θ d, d = y - y'."""
    half_k = b.math("MULTIPLY", k, 0.5)
    theta = b.math("MULTIPLY_ADD", coord, k, b.math("MULTIPLY", b.math("MULTIPLY", k, b.inp("Center")), -1.0))
    half = b.math("SINE", b.math("MULTIPLY_ADD", coord, half_k,
                                 b.math("MULTIPLY", b.math("MULTIPLY", half_k, b.inp("Center")), -1.0)))
    sin_t = b.math("SINE", theta)
    versin_t = b.math("MULTIPLY", b.math("MULTIPLY", half, half), 2.0)
    u = b.math("SUBTRACT", b.math("DIVIDE", 1.0, k), b.vmath("DOT_PRODUCT", p, toward))
    d = b.math("SUBTRACT", t, clamped)
    dy = b.math("SUBTRACT", b.math("MULTIPLY_ADD", sin_t, u, b.math("SUBTRACT", b.inp("Center"), clamped)),
                b.math("MULTIPLY", versin_t, d))
    dz = b.math("MULTIPLY_ADD", sin_t, d, b.math("MULTIPLY", versin_t, u))
    return b.vmath("MULTIPLY_ADD", toward, dz, b.vmath("MULTIPLY_ADD", along, dy, p))


def _deformed(b: Builder, kind: str, p_obj, frame, along, k):
    """The deformed object-space position of the points at `p_obj` (strength and falloff included)."""
    transform, inverse, identity = frame
    local = b.result("FunctionNodeTransformPoint", "Vector", {"Vector": p_obj, "Transform": inverse})
    p = b.switch("VECTOR", identity, local, p_obj)
    t = b.vmath("DOT_PRODUCT", p, along)
    clamped, coord = _profile_coordinate(b, t)
    if kind == TAPER:
        q = _taper(b, p, along, coord)
    elif kind == TWIST:
        q = _twist(b, p, along, coord)
    else:
        q = _bend(b, p, along, _next_axis(b, along), t, clamped, coord, k)
    mix = b.result("ShaderNodeMix", "Result", {"Factor": _weight(b, t, clamped), "A": p, "B": q},
                   data_type="VECTOR", clamp_factor=False)
    full = _compare_float(b, b.inp("Strength"), 1.0)
    no_falloff = b.math("LESS_THAN", b.inp("Falloff"), 1e-30)
    plain = _boolean(b, "AND", full, no_falloff)
    mixed = b.switch("VECTOR", plain, mix, q)
    back = b.result("FunctionNodeTransformPoint", "Vector", {"Vector": mixed, "Transform": transform})
    return b.switch("VECTOR", identity, back, mixed)


_FIELD_INPUTS = (("Position", "NodeSocketVector"), ("Along", "NodeSocketVector"),
                 ("Transform", "NodeSocketMatrix"), ("Inverse", "NodeSocketMatrix"), ("Identity", "NodeSocketBool"))


def _field_group(kind: str, name: str) -> bpy.types.NodeTree:
    """The inner group F(position) with the one Profile curve, used for points and both Bézier handles."""
    tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
    for socket_name, socket_type in _FIELD_INPUTS:
        add_input(tree, socket_name, socket_type)
    for item in list(tree_inputs(kind)):
        add_input(tree, item[0], item[1], **item[2])
    tree.interface.new_socket("Position", in_out="OUTPUT", socket_type="NodeSocketVector")
    b = Builder(tree)
    k = b.math("MULTIPLY", b.inp("Factor"), b.inp("Curvature")) if kind == BEND else None
    frame = (b.inp("Transform"), b.inp("Inverse"), b.inp("Identity"))
    b.output(_deformed(b, kind, b.inp("Position"), frame, b.inp("Along"), k), "Position")
    b.arrange()
    return tree


def tree_inputs(kind: str):
    """(name, socket type, properties) of the parameters the inner group takes from the modifier."""
    yield "Factor", "NodeSocketFloat", {"default": 1.0}
    for name, default, _ in PARAMETERS[kind]:
        yield name, "NodeSocketFloat", {"default": default}
    yield "Lower", "NodeSocketFloat", {"default": -1.0}
    yield "Upper", "NodeSocketFloat", {"default": 1.0}
    yield "Use Profile", "NodeSocketBool", {"default": False}
    yield "Strength", "NodeSocketFloat", {"default": 1.0}
    yield "Falloff", "NodeSocketFloat", {"default": 0.0}


def build_group(kind: str, name: Optional[str] = None) -> bpy.types.NodeTree:
    """A new node group for `kind` (TAPER, TWIST, BEND), named GROUP_NAMES[kind] unless `name` is given.

    The deformation F lives in an inner group (with the Profile curve) used three times: Bézier
    handles are made free (F does not keep them aligned) and deformed like points, each first set to
    F(h) - F(p) + p so that Set Position, which moves free handles along with their point, leaves it at F(h).
    """
    if kind not in KINDS:
        raise ValueError(f"deformer type must be one of {KINDS}, got {kind!r}")
    tree = new_modifier_tree(name or GROUP_NAMES[kind])
    tree[KIND_PROPERTY] = kind
    _interface(tree, kind)
    inner = _field_group(kind, f"{tree.name} Field")
    b = Builder(tree)
    transform, inverse, identity = _origin_frame(b)
    along = _axis_vector(b)

    def deformed(position):
        node = b.node("GeometryNodeGroup", node_tree=inner)
        for socket_name, value in (("Position", position), ("Along", along), ("Transform", transform),
                                   ("Inverse", inverse), ("Identity", identity)):
            b.set(compat.socket(node, socket_name), value)
        for item in tree_inputs(kind):
            b.set(compat.socket(node, item[0]), b.inp(item[0]))
        return compat.socket(node, "Position", out=True)

    p_obj = b.result("GeometryNodeInputPosition", "Position")
    moved_p = deformed(p_obj)
    handles = b.node("GeometryNodeInputCurveHandlePositions")
    curve = b.result("GeometryNodeCurveSetHandles", "Curve", {"Curve": b.inp("Geometry")}, handle_type="FREE",
                     mode={"LEFT", "RIGHT"})
    for side in ("LEFT", "RIGHT"):
        handle = compat.socket(handles, side.title(), out=True)
        target = b.vmath("ADD", b.vmath("SUBTRACT", deformed(handle), moved_p), p_obj)
        curve = b.result("GeometryNodeSetCurveHandlePositions", "Curve", {"Curve": curve, "Position": target},
                         mode=side)
    # the handle nodes run only when there are curves (a lazy Switch): fed a mesh alone they put an
    # "unsupported type" note in the modifier panel
    curves = b.node("GeometryNodeAttributeDomainSize", {"Geometry": b.inp("Geometry")}, component="CURVE")
    geometry = b.switch("GEOMETRY", b.math("GREATER_THAN", compat.socket(curves, "Point Count", out=True), 0.0),
                        b.inp("Geometry"), curve)
    result = b.result("GeometryNodeSetPosition", "Geometry", {"Geometry": geometry, "Position": moved_p})
    if kind == BEND:
        flat = _compare_float(b, b.math("MULTIPLY", b.inp("Factor"), b.inp("Curvature")), 0.0)
        result = b.switch("GEOMETRY", flat, result, b.inp("Geometry"))
    b.output(result)
    b.arrange()
    item = next(i for i in tree.interface.items_tree if getattr(i, "name", "") == "Axis" and i.item_type == "SOCKET")
    item.default_value = DEFAULT_AXIS[kind]
    return tree


def field_group(tree: bpy.types.NodeTree) -> bpy.types.NodeTree:
    """The inner group (the deformation and its Profile curve) of a KeyAnim deformer group."""
    inner = next((n.node_tree for n in tree.nodes if n.bl_idname == "GeometryNodeGroup" and n.node_tree), None)
    if inner is None:
        raise ValueError(f"node group {tree.name!r} is not a KeyAnim deformer (no inner field group)")
    return inner


def profile_node(tree: bpy.types.NodeTree) -> bpy.types.Node:
    """The Float Curve node f_w(w) that points and handles of a KeyAnim deformer group share."""
    node = field_group(tree).nodes.get(PROFILE_NODE)
    if node is None:
        raise ValueError(f"node group {tree.name!r} has no {PROFILE_NODE!r} node: not a KeyAnim deformer")
    return node


def profile_mapping(tree: bpy.types.NodeTree) -> bpy.types.CurveMapping:
    """The CurveMapping of the group's Profile node (f_w over w = 0..1)."""
    return profile_node(tree).mapping


def set_profile(tree: bpy.types.NodeTree, points: Iterable[Sequence[float]], handle: str = "AUTO") -> None:
    """Replace the profile curve by `points` (w, f) with w in 0..1, sorted by w (at least two)."""
    pts = sorted((float(w), float(f)) for w, f in points)
    if len(pts) < 2:
        raise ValueError("a profile needs at least two points")
    if pts[0][0] < 0.0 or pts[-1][0] > 1.0:
        raise ValueError(f"profile points must have w in 0..1, got {pts[0][0]}..{pts[-1][0]}")
    mapping = profile_mapping(tree)
    ys = [f for _, f in pts]
    mapping.clip_min_y, mapping.clip_max_y = min(0.0, min(ys)), max(1.0, max(ys))
    curve = mapping.curves[0]
    while len(curve.points) > 2:
        curve.points.remove(curve.points[-1])
    curve.points[0].location, curve.points[1].location = pts[0], pts[-1]
    for w, f in pts[1:-1]:
        curve.points.new(w, f)
    for point in curve.points:
        point.handle_type = handle
    mapping.update()


def evaluate_profile(tree: bpy.types.NodeTree, w: Sequence[float]) -> list[float]:
    """The profile f_w(w) as Blender evaluates it (for tests and for the core reference)."""
    mapping = profile_mapping(tree)
    mapping.initialize()
    curve = mapping.curves[0]
    return [mapping.evaluate(curve, float(x)) for x in w]


def set_inputs(modifier: bpy.types.Modifier, **values: Any) -> None:
    """Set modifier inputs by name ("Use Profile" as use_profile): Axis takes "X"/"Y"/"Z", Origin an object."""
    tree = modifier.node_group
    for key, value in values.items():
        name = key.replace("_", " ").title() if key.islower() else key
        identifier = input_identifier(tree, name)
        if name == "Axis":
            compat.set_modifier_menu(modifier, identifier, value, axis_value(value))
        else:
            compat.set_modifier_input(modifier, identifier, value)
    modifier.id_data.update_tag()


def set_strength_attribute(modifier: bpy.types.Modifier, name: str) -> None:
    """Read Strength from the vertex group or attribute `name` (the modifier's attribute toggle)."""
    compat.use_modifier_attribute(modifier, input_identifier(modifier.node_group, "Strength"), name)
    modifier.id_data.update_tag()

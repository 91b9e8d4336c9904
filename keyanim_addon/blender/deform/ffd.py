"""Geometry-node groups "KeyAnim FFD" and "KeyAnim EFFD", and the mesh cages that drive them.

The FFD cage is a mesh object with integer point attributes lattice_i/j/k (created in lattice
order, first axis fastest); the group finds each control point by these attributes, so reordering
the vertices does no harm, and a cage without them switches the deformation off. The rest box is
kept apart from the cage, as modifier inputs in the deformed object's space; the group evaluates
the Bernstein sum of the cage's displacements in a repeat zone over the (i, j) rows with the k
terms unrolled, about (l+1)(m+1)(n+2) vector multiply-adds per point. The EFFD group reads the local coordinates that
the core's Newton inversion stored on the object (attributes keyanim_effd_cell, keyanim_effd_stu)
and the cage's rest attribute; it sorts the cage by its lattice_index attribute, and for joined boxes
derives the shared face from its neighbour rows (Smooth Join: C1 across the join, as core.join_c1).
A cage that does not fit switches the deformation off and shows a Warning on the modifier.
"""

from __future__ import annotations

import zlib
from math import comb
from typing import Sequence

import bpy
import numpy as np

from ...core.deform import ffd as core
from .. import compat
from .barr import PROFILE_NODE
from ..nodetree import Builder, add_input, input_value, new_modifier_tree, set_input_value

FFD_MODIFIER = "KeyAnim FFD"
EFFD_MODIFIER = "KeyAnim EFFD"
INDEX_ATTRIBUTES = ("lattice_i", "lattice_j", "lattice_k")
REST_ATTRIBUTE = "keyanim_rest"
LATTICE_INDEX_ATTRIBUTE = "lattice_index"  # EFFD cage: each vertex's index in the core's cage order
CELL_ATTRIBUTE = "keyanim_effd_cell"
STU_ATTRIBUTE = "keyanim_effd_stu"
DELTA_ATTRIBUTE = "keyanim_effd_delta"  # stored on the group's sorted copy of the cage only
REST_SIGNATURE = "keyanim_effd_rest"  # mesh custom property: vertex count and checksum the coordinates are for
GROUP_KEY = "keyanim_ffd_group"  # custom property: which layout a group was built for
GROUP_VERSION_KEY = "keyanim_ffd_version"
GROUP_VERSION = 3  # 2: cage read by lattice index (EFFD), Smooth Join, warnings on a broken cage; 3: rest box hidden
CAGE_WARNING = "KeyAnim: the cage does not match the lattice (vertex count or lattice indices); not deformed"
GN_FACE_TOLERANCE = 1e-5  # float32 projection noise is ~1e-7 of the box; keep faces inside

Socket = bpy.types.NodeSocket


def ffd_group_name(degrees: Sequence[int]) -> str:
    """Name of the FFD group for one resolution, e.g. 'KeyAnim FFD 4x4x4'."""
    return f"{FFD_MODIFIER} " + "x".join(str(d + 1) for d in degrees)


def _common_inputs(tree: bpy.types.NodeTree) -> None:
    """Cage, Factor and the optional factor curve over w, shared by FFD and EFFD."""
    add_input(tree, "Cage", "NodeSocketObject", description="Mesh cage; its points carry their lattice indices")
    add_input(tree, "Factor", "NodeSocketFloat", 1.0, "Scales the displacement (key it to animate)",
              min_value=-10.0, max_value=10.0)
    add_input(tree, "Use W Curve", "NodeSocketBool", False, "Weight the displacement by the Float Curve over w")


def _bernstein(b: Builder, x: Socket, degree: int) -> list[Socket]:
    """Bernstein basis B_i^n(x), i = 0..n, as float fields (powers shared)."""
    one_minus = b.math("SUBTRACT", 1.0, x)
    xp, yp = [None, x], [None, one_minus]
    for _ in range(2, degree + 1):
        xp.append(b.math("MULTIPLY", xp[-1], x))
        yp.append(b.math("MULTIPLY", yp[-1], one_minus))
    basis = []
    for i in range(degree + 1):
        terms = [t for t in (xp[i], yp[degree - i]) if t is not None]
        value = terms[0] if len(terms) == 1 else b.math("MULTIPLY", terms[0], terms[1])
        if comb(degree, i) != 1:
            value = b.math("MULTIPLY", value, float(comb(degree, i)))
        basis.append(value)
    return basis


def _as_vector(b: Builder, value: Socket) -> Socket:
    """A float field as a vector field (x = y = z = value), converted once for reuse."""
    return b.result("ShaderNodeCombineXYZ", "Vector", {"X": value, "Y": value, "Z": value})


def _factor(b: Builder, w: Socket, enabled: Socket) -> Socket:
    """Factor times (Use W Curve ? FloatCurve(w) : 1), times the cage-is-valid flag."""
    curve = b.result("ShaderNodeFloatCurve", "Value", {"Factor": 1.0, "Value": w}, name=PROFILE_NODE,
                     label="Factor curve f_w(w)")
    shaped = b.switch("FLOAT", b.inp("Use W Curve"), 1.0, curve)
    return b.math("MULTIPLY", b.math("MULTIPLY", b.inp("Factor"), shaped), enabled)


def _cage(b: Builder, count: int) -> tuple[Socket, Socket]:
    """The cage geometry in the object's space and a 1/0 flag: does it have `count` points."""
    info = b.node("GeometryNodeObjectInfo", {"Object": b.inp("Cage")}, transform_space="RELATIVE")
    geometry = compat.socket(info, "Geometry", out=True)
    return geometry, _has_points(b, geometry, count)


def _has_points(b: Builder, mesh: Socket, count: int) -> Socket:
    """1 when the mesh `mesh` has `count` points, else 0."""
    size = b.result("GeometryNodeAttributeDomainSize", "Point Count", {"Geometry": mesh}, component="MESH")
    ok = b.result("FunctionNodeCompare", "Result", {"A": size, "B": count}, data_type="INT", operation="EQUAL")
    return b.switch("FLOAT", ok, 0.0, 1.0)


def _named(b: Builder, name: str, data_type: str) -> Socket:
    """A Named Attribute field."""
    return b.result("GeometryNodeInputNamedAttribute", "Attribute", {"Name": name}, data_type=data_type)


def _sample(b: Builder, geometry: Socket, value: Socket, index: Socket | int) -> Socket:
    """Sample Index of a vector field on the cage's points (a field: evaluated once per point)."""
    return b.result("GeometryNodeSampleIndex", "Value", {"Geometry": geometry, "Value": value, "Index": index},
                    data_type="FLOAT_VECTOR", domain="POINT")


def _cage_value(b: Builder, geometry: Socket, value: Socket, key: Socket, index: "int | Socket") -> Socket:
    """The value of a vector field at the cage point whose lattice index `key` is `index`, as a single value.

    Attribute Statistic over that one point: found by its stored lattice index, not its vertex
    order, and computed once on the cage (a Sample Index with a constant index is still a
    per-point field, about 1.5 ms per node on a million points).
    """
    pick = _near(b, key, index if isinstance(index, Socket) else float(index))
    return b.result("GeometryNodeAttributeStatistic", "Mean", {"Geometry": geometry, "Selection": pick,
                                                              "Attribute": value},
                    data_type="FLOAT_VECTOR", domain="POINT")


def _near(b: Builder, a: Socket, value: "float | Socket") -> Socket:
    """Whether the float `a` is within 0.25 of `value` (indices held in floats)."""
    return b.result("FunctionNodeCompare", "Result", {"A": a, "B": value, "Epsilon": 0.25}, data_type="FLOAT",
                    operation="EQUAL")


def _lattice_key(b: Builder, degrees: Sequence[int]) -> Socket:
    """Each cage point's lattice index i + (l+1)(j + (m+1)k) from its lattice_i/j/k attributes (float)."""
    i, j, k = (_named(b, name, "INT") for name in INDEX_ATTRIBUTES)
    inner = b.math("MULTIPLY_ADD", k, float(degrees[1] + 1), j)
    return b.math("MULTIPLY_ADD", inner, float(degrees[0] + 1), i)


def _keys_valid(b: Builder, geometry: Socket, key: Socket, count: int, valid: Socket) -> Socket:
    """1 when the cage's lattice indices run over 0..count-1 (min, max and sum agree), times `valid`."""
    stat = b.node("GeometryNodeAttributeStatistic", {"Geometry": geometry, "Attribute": key}, data_type="FLOAT",
                  domain="POINT")
    checks = [("Min", 0.0), ("Max", count - 1.0), ("Sum", count * (count - 1) / 2.0)]
    for output, expected in checks:
        same = _near(b, compat.socket(stat, output, out=True), expected)
        valid = b.math("MULTIPLY", valid, b.switch("FLOAT", same, 0.0, 1.0))
    return valid


def _warn_unless(b: Builder, valid: Socket, message: str) -> Socket:
    """`valid` (1/0) passed through a Warning node, which shows `message` on the modifier when it is 0."""
    bad = b.math("LESS_THAN", valid, 0.5)
    shown = b.result("GeometryNodeWarning", "Show", {"Show": bad, "Message": message}, warning_type="ERROR")
    return b.switch("FLOAT", shown, 1.0, 0.0)


def _template(name: str) -> str:
    """Hidden name of a group's template; the version keeps older files' templates from being reused."""
    return f".{name} template v{GROUP_VERSION}"


def _new_template(name: str) -> bpy.types.NodeTree:
    """An empty template group for `name`, tagged with its layout and version, kept in the file."""
    tree = new_modifier_tree(_template(name))
    tree[GROUP_KEY] = name
    tree[GROUP_VERSION_KEY] = GROUP_VERSION
    tree.use_fake_user = True  # kept in the file: copies for further modifiers take milliseconds
    return tree


def _current(mod: bpy.types.Modifier, name: str) -> bool:
    """Whether a modifier's group is the current version of the group `name`."""
    tree = mod.node_group
    return tree is not None and tree.get(GROUP_KEY) == name and tree.get(GROUP_VERSION_KEY) == GROUP_VERSION


def _finish(b: Builder, offset: Socket, weight: Socket) -> None:
    """Set Position with Offset = weight * offset, then the group output."""
    moved = b.vmath("SCALE", offset, scale=weight)
    b.output(b.result("GeometryNodeSetPosition", "Geometry", {"Geometry": b.inp("Geometry"), "Offset": moved}))


def _layout(tree: bpy.types.NodeTree) -> None:
    """Lay nodes out on a grid in creation order so the editor shows something readable."""
    for n, node in enumerate(tree.nodes):
        node.location = (220.0 * (n // 12), -180.0 * (n % 12))


def _own_copy(template: bpy.types.NodeTree, name: str) -> bpy.types.NodeTree:
    """A modifier's own copy of a template group, so its factor curve can be edited on its own."""
    tree = template.copy()
    tree.name = name
    tree.use_fake_user = False
    return tree


def _pick(b: Builder, index: Socket, fields: list) -> Socket:
    """Index Switch over float fields by a single-value index (only the chosen field is used)."""
    node = b.node("GeometryNodeIndexSwitch", data_type="FLOAT")
    while len(node.index_switch_items) < len(fields):
        node.index_switch_items.new()
    b.set(compat.socket(node, "Index"), index)
    for item, field in enumerate(fields):
        b.set(compat.socket(node, str(item)), field)
    return compat.socket(node, "Output", out=True)


def _row_repeat(b: Builder, l: int, m: int) -> tuple:
    """A repeat zone over the (l+1)(m+1) lattice rows: its input and output nodes, the row index and i, j."""
    start, end = b.node("GeometryNodeRepeatInput"), b.node("GeometryNodeRepeatOutput")
    start.pair_with_output(end)
    end.repeat_items.new("VECTOR", "Offset")
    compat.socket(start, "Iterations").default_value = (l + 1) * (m + 1)
    row = compat.socket(start, "Iteration", out=True)
    i = b.math("FLOORED_MODULO", row, float(l + 1))
    j = b.math("FLOOR", b.math("DIVIDE", b.math("ADD", row, 0.5), float(l + 1)))
    return start, end, row, i, j


def _rows_in_zone(b: Builder, geometry: Socket, delta: Socket, key: Socket, bs: list, bt: list, bu: list
                  ) -> Socket:
    """sum_ijk bs_i bt_j bu_k D_ijk as a repeat zone over the (i, j) rows, the k terms unrolled inside.

    The node count grows with the degree along w only, so any resolution builds in a moment (9x9x9:
    0.6 s, 215 nodes; unrolled, 4x4x4 took 3-7 s for 322 nodes, Blender's node creation being
    superlinear); the iterations expand into one field that evaluates as fast as the unrolled sum.
    """
    l, m, n = len(bs) - 1, len(bt) - 1, len(bu) - 1
    bu_vec = [_as_vector(b, w) for w in bu]
    start, end, row, i, j = _row_repeat(b, l, m)
    acc = None
    for k in range(n + 1):
        index = b.math("ADD", row, float((l + 1) * (m + 1) * k))
        d = _cage_value(b, geometry, delta, key, index)
        acc = b.vmath("SCALE", d, scale=bu[k]) if acc is None else b.vmath("MULTIPLY_ADD", d, bu_vec[k], acc)
    weight = b.math("MULTIPLY", _pick(b, i, bs), _pick(b, j, bt))
    return _close_repeat(b, start, end, b.vmath("MULTIPLY_ADD", acc, _as_vector(b, weight),
                                                compat.socket(start, "Offset", out=True)))


def _close_repeat(b: Builder, start: bpy.types.Node, end: bpy.types.Node, offset: Socket) -> Socket:
    """Feed the repeat zone's next Offset with `offset`; the zone's final Offset."""
    b.set(compat.socket(end, "Offset"), offset)
    return compat.socket(end, "Offset", out=True)


def ffd_group(degrees: Sequence[int]) -> bpy.types.NodeTree:
    """The FFD template group for one lattice resolution (hidden name, kept in the file), built on first use."""
    l, m, n = core.lattice_shape(tuple(degrees))
    l, m, n = l - 1, m - 1, n - 1
    tree = bpy.data.node_groups.get(_template(ffd_group_name((l, m, n))))
    if tree is not None:
        return tree
    tree = _new_template(ffd_group_name((l, m, n)))
    _common_inputs(tree)
    add_input(tree, "Extend", "NodeSocketBool", False, "Move points outside the box with the nearest face")
    # the rest box is KeyAnim's record of the cage frame, not a control: hidden from the modifier panel
    add_input(tree, "Origin", "NodeSocketVector", (0.0, 0.0, 0.0), "Rest box corner (object space)",
              hide_in_modifier=True)
    for axis, default in zip("STU", np.eye(3)):
        add_input(tree, f"Axis {axis}", "NodeSocketVector", tuple(default), f"Rest box edge {axis} (object space)",
                  hide_in_modifier=True)
    b = Builder(tree)
    origin, axes = b.inp("Origin"), [b.inp(f"Axis {a}") for a in "STU"]
    count = (l + 1) * (m + 1) * (n + 1)
    geometry, valid = _cage(b, count)
    key = _lattice_key(b, (l, m, n))
    valid = _warn_unless(b, _keys_valid(b, geometry, key, count, valid), CAGE_WARNING)
    # rest lattice point of each cage vertex from its stored indices: O + i/l S + j/m T + k/n U
    rest = origin
    for name_, axis, deg in zip(INDEX_ATTRIBUTES, axes, (l, m, n)):
        frac = b.math("DIVIDE", _named(b, name_, "INT"), float(deg))
        rest = b.vmath("MULTIPLY_ADD", axis, _as_vector(b, frac), rest)
    delta = b.vmath("SUBTRACT", b.result("GeometryNodeInputPosition", "Position"), rest)
    # local coordinates by the course's projection; dual vectors are single values
    rel = b.vmath("SUBTRACT", b.result("GeometryNodeInputPosition", "Position"), origin)
    coords, raw = [], []
    for a in range(3):
        normal = b.vmath("CROSS_PRODUCT", axes[(a + 1) % 3], axes[(a + 2) % 3])
        dual = b.vmath("SCALE", normal, scale=b.math("DIVIDE", 1.0, b.vmath("DOT_PRODUCT", normal, axes[a])))
        x = b.vmath("DOT_PRODUCT", rel, dual)
        raw.append(x)
        coords.append(b.result("ShaderNodeClamp", "Result", {"Value": x, "Min": 0.0, "Max": 1.0}))
    outside = b.math("MAXIMUM", b.math("MAXIMUM", b.math("ABSOLUTE", b.math("SUBTRACT", raw[0], coords[0])),
                                       b.math("ABSOLUTE", b.math("SUBTRACT", raw[1], coords[1]))),
                     b.math("ABSOLUTE", b.math("SUBTRACT", raw[2], coords[2])))
    inside = b.math("LESS_THAN", outside, GN_FACE_TOLERANCE)
    region = b.switch("FLOAT", b.inp("Extend"), inside, 1.0)
    weight = b.math("MULTIPLY", _factor(b, coords[2], valid), region)
    bs, bt, bu = (_bernstein(b, x, d) for x, d in zip(coords, (l, m, n)))
    offset = _rows_in_zone(b, geometry, delta, key, bs, bt, bu)
    _finish(b, offset, weight)
    _layout(tree)
    return tree


def effd_group_name(kind: str, degrees: Sequence[int], sectors: int) -> str:
    """Name of the EFFD group for one lattice layout, e.g. 'KeyAnim EFFD CYLINDER 2x4x4 s4'."""
    size = "x".join(str(d + 1) for d in degrees)
    return f"{EFFD_MODIFIER} {kind} {size}" + (f" s{sectors}" if kind == "CYLINDER" else "")


def _effd_row_indices(b: Builder, lattice: core.CellLattice, cell: Socket, a: Socket, bb: Socket) -> list:
    """Cage indices of the cell-local control points (a, bb, c), c = 0..n, for the point's cell.

    a and bb are the repeat zone's single values, cell a per-point field; see core's cage orders.
    """
    l, m, n = lattice.degrees
    if lattice.kind == "JOINED":
        width = 2 * l + 1
        base = b.math("MULTIPLY_ADD", cell, float(l), b.math("MULTIPLY_ADD", bb, float(width), a))
        return [b.math("ADD", base, float(width * (m + 1) * c)) for c in range(n + 1)]
    around = 3 * lattice.sectors
    ring = b.math("MODULO", b.math("MULTIPLY_ADD", cell, 3.0, bb), float(around))  # wraps around the axis
    rim = b.math("MULTIPLY_ADD", ring, float(l), b.math("ADD", a, float(n)))
    on_axis = b.math("LESS_THAN", a, 0.5)
    return [b.switch("FLOAT", on_axis, b.math("ADD", rim, float(l * around * c)), float(c)) for c in range(n + 1)]


def _sorted_cage(b: Builder, count: int) -> tuple[Socket, Socket, Socket]:
    """The EFFD cage sorted into lattice order by its lattice_index attribute, its Object Info, and a 1/0 flag.

    The flag is 1 when the cage has `count` points whose indices, sorted, are exactly 0..count-1
    (a missing attribute reads 0 everywhere and fails); otherwise a Warning node says so.
    """
    info = b.node("GeometryNodeObjectInfo", {"Object": b.inp("Cage")}, transform_space="RELATIVE")
    key = _named(b, LATTICE_INDEX_ATTRIBUTE, "INT")
    ordered = b.result("GeometryNodeSortElements", "Geometry",
                       {"Geometry": compat.socket(info, "Geometry", out=True), "Sort Weight": key}, domain="POINT")
    misplaced = b.math("ABSOLUTE", b.math("SUBTRACT", key, b.result("GeometryNodeInputIndex", "Index")))
    worst = b.result("GeometryNodeAttributeStatistic", "Max", {"Geometry": ordered, "Attribute": misplaced},
                     data_type="FLOAT", domain="POINT")
    in_order = b.math("LESS_THAN", worst, 0.5)
    valid = b.math("MULTIPLY", _has_points(b, ordered, count), in_order)
    return ordered, info, _warn_unless(b, valid, CAGE_WARNING)


def _smooth_join(b: Builder, cage: Socket, delta: Socket, lattice: core.CellLattice) -> Socket:
    """Cage displacements with the shared face of a JOINED lattice set for C1 (core.join_c1), if Smooth Join.

    Evaluated on the (sorted) cage's points only: a face point takes h_b/(h_a+h_b) of its left
    neighbour's displacement plus h_a/(h_a+h_b) of its right one, h = rest spacing across the join.
    Rest face points lie on the line between their neighbours, so this is join_c1 of the positions.
    """
    width = 2 * lattice.degrees[0] + 1
    index = b.result("GeometryNodeInputIndex", "Index")
    column = b.math("FLOORED_MODULO", index, float(width))
    on_face = _near(b, column, float(lattice.degrees[0]))
    use = b.result("FunctionNodeBooleanMath", "Boolean", {"Boolean": on_face, "Boolean_001": b.inp("Smooth Join")},
                   operation="AND")
    rest = _named(b, REST_ATTRIBUTE, "FLOAT_VECTOR")
    left, right = b.math("SUBTRACT", index, 1.0), b.math("ADD", index, 1.0)
    h_a = b.vmath("DISTANCE", rest, _sample(b, cage, rest, left))
    h_b = b.vmath("DISTANCE", rest, _sample(b, cage, rest, right))
    total = b.math("ADD", h_a, h_b)
    blend = b.vmath("MULTIPLY_ADD", _sample(b, cage, delta, left), _as_vector(b, b.math("DIVIDE", h_b, total)),
                    b.vmath("SCALE", _sample(b, cage, delta, right), scale=b.math("DIVIDE", h_a, total)))
    return b.switch("VECTOR", use, delta, blend)


def effd_group(lattice: core.CellLattice) -> bpy.types.NodeTree:
    """The EFFD template group for one layout: the Bernstein sum over the point's cell, rows in a repeat zone.

    The cage is sorted by its lattice_index attribute first, so its vertex order does not matter;
    its displacements (with the join made C1 for JOINED and Smooth Join on) are stored on it once.
    """
    l, m, n = lattice.degrees
    name = effd_group_name(lattice.kind, lattice.degrees, lattice.sectors)
    tree = bpy.data.node_groups.get(_template(name))
    if tree is not None:
        return tree
    tree = _new_template(name)
    _common_inputs(tree)
    if lattice.kind == "JOINED":
        add_input(tree, "Smooth Join", "NodeSocketBool", True, "Keep the deformation's slope continuous (C1) "
                  "across the join: the shared face follows its neighbour rows, its own cage points are ignored")
    b = Builder(tree)
    cage, info, valid = _sorted_cage(b, len(lattice.points))
    # rest points are stored in the cage's own space: carry them into the object's space like positions
    rest = _named(b, REST_ATTRIBUTE, "FLOAT_VECTOR")
    scaled = b.vmath("MULTIPLY", rest, compat.socket(info, "Scale", out=True))
    rotated = b.result("FunctionNodeRotateVector", "Vector",
                       {"Vector": scaled, "Rotation": compat.socket(info, "Rotation", out=True)})
    rest_obj = b.vmath("ADD", rotated, compat.socket(info, "Location", out=True))
    delta = b.vmath("SUBTRACT", b.result("GeometryNodeInputPosition", "Position"), rest_obj)
    if lattice.kind == "JOINED":
        delta = _smooth_join(b, cage, delta, lattice)
    cage = b.result("GeometryNodeStoreNamedAttribute", "Geometry",
                    {"Geometry": cage, "Name": DELTA_ATTRIBUTE, "Value": delta}, data_type="FLOAT_VECTOR",
                    domain="POINT")
    delta = _named(b, DELTA_ATTRIBUTE, "FLOAT_VECTOR")
    cell = _named(b, CELL_ATTRIBUTE, "INT")
    stu = b.node("ShaderNodeSeparateXYZ", {"Vector": _named(b, STU_ATTRIBUTE, "FLOAT_VECTOR")})
    coords = [compat.socket(stu, axis, out=True) for axis in "XYZ"]
    located = b.math("GREATER_THAN", cell, -0.5)
    weight = b.math("MULTIPLY", _factor(b, coords[2], valid), located)
    bs, bt, bu = (_bernstein(b, x, d) for x, d in zip(coords, (l, m, n)))
    bu_vec = [_as_vector(b, w) for w in bu]
    start, end, _row, i, j = _row_repeat(b, l, m)
    acc = None
    for k, index in enumerate(_effd_row_indices(b, lattice, cell, i, j)):
        d = _sample(b, cage, delta, index)
        acc = b.vmath("SCALE", d, scale=bu[k]) if acc is None else b.vmath("MULTIPLY_ADD", d, bu_vec[k], acc)
    weight_row = b.math("MULTIPLY", _pick(b, i, bs), _pick(b, j, bt))
    offset = _close_repeat(b, start, end, b.vmath("MULTIPLY_ADD", acc, _as_vector(b, weight_row),
                                                  compat.socket(start, "Offset", out=True)))
    _finish(b, offset, weight)
    _layout(tree)
    return tree


# --- cages and modifiers ---

def _lattice_edges(degrees: Sequence[int]) -> np.ndarray:
    """Edges between lattice neighbours along each axis (vertex index = lattice index)."""
    shape = tuple(d + 1 for d in degrees)
    idx = np.arange(np.prod(shape)).reshape(shape[::-1]).transpose(2, 1, 0)  # idx[i, j, k]
    edges = [np.stack([np.moveaxis(idx, a, 0)[:-1].ravel(), np.moveaxis(idx, a, 0)[1:].ravel()], 1)
             for a in range(3)]
    return np.concatenate(edges)


def new_cage(name: str, points: np.ndarray, edges: np.ndarray, matrix, collection,
             indices: np.ndarray | None = None) -> bpy.types.Object:
    """A wire mesh cage with `points` (cage space) in lattice order, lattice_i/j/k and a rest attribute."""
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(points))
    mesh.vertices.foreach_set("co", np.asarray(points, dtype=np.float32).ravel())
    mesh.edges.add(len(edges))
    mesh.edges.foreach_set("vertices", np.asarray(edges, dtype=np.int32).ravel())
    mesh.update()
    if indices is not None:
        for axis, attr in enumerate(INDEX_ATTRIBUTES):
            mesh.attributes.new(attr, "INT", "POINT").data.foreach_set("value", indices[:, axis].astype(np.int32))
    rest = mesh.attributes.new(REST_ATTRIBUTE, "FLOAT_VECTOR", "POINT")
    rest.data.foreach_set("vector", np.asarray(points, dtype=np.float32).ravel())
    cage = bpy.data.objects.new(name, mesh)
    cage.matrix_world = matrix
    cage.display_type = "WIRE"
    cage.show_in_front = True
    cage.hide_render = True
    collection.objects.link(cage)
    return cage


def new_ffd_cage(name: str, box: core.Box, degrees: Sequence[int], matrix, collection) -> bpy.types.Object:
    """An FFD cage at the rest lattice of `box` (cage space), the box kept as a custom property."""
    cage = new_cage(name, core.lattice_points(box, tuple(degrees)), _lattice_edges(degrees), matrix,
                    collection, core.lattice_indices(tuple(degrees)))
    cage["keyanim_ffd"] = {"degrees": list(degrees), "origin": box.origin.tolist(),
                           "axes": box.axes.ravel().tolist()}
    return cage


def cage_box(cage: bpy.types.Object) -> tuple[core.Box, tuple[int, int, int]]:
    """The rest box (cage space) and degrees stored on an FFD cage; ValueError if it is none."""
    recipe = cage.get("keyanim_ffd")
    if recipe is None:
        raise ValueError(f"{cage.name!r} is not a KeyAnim FFD cage (no keyanim_ffd recipe)")
    degrees = tuple(int(d) for d in recipe["degrees"])
    return core.Box(np.array(recipe["origin"]), np.array(recipe["axes"]).reshape(3, 3)), degrees


def cage_positions(cage: bpy.types.Object) -> np.ndarray:
    """Vertex positions of a cage mesh (cage space, float64)."""
    co = np.empty(len(cage.data.vertices) * 3, dtype=np.float32)
    cage.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def check_cage(cage: bpy.types.Object, degrees: Sequence[int]) -> None:
    """Raise ValueError unless `cage` is a mesh with one vertex per lattice point, each with its lattice_i/j/k."""
    if cage.type != "MESH":
        raise ValueError(f"cage {cage.name!r} is a {cage.type}, not a mesh")
    shape = tuple(d + 1 for d in degrees)
    total = int(np.prod(shape))
    count = len(cage.data.vertices)
    if count != total:
        raise ValueError(f"cage {cage.name!r} has {count} vertices, a {'x'.join(map(str, shape))} lattice "
                         f"needs {total}")
    index = np.zeros((count, 3), dtype=np.int64)
    for axis, attr in enumerate(INDEX_ATTRIBUTES):
        layer = cage.data.attributes.get(attr)
        if layer is None or layer.domain != "POINT" or layer.data_type != "INT":
            raise ValueError(f"cage {cage.name!r} lacks the integer point attribute {attr!r}")
        values = np.empty(count, dtype=np.int32)
        layer.data.foreach_get("value", values)
        index[:, axis] = values
    key = index[:, 0] + shape[0] * (index[:, 1] + shape[1] * index[:, 2])
    if np.any((index < 0) | (index >= shape)) or not np.array_equal(np.sort(key), np.arange(total)):
        raise ValueError(f"cage {cage.name!r}: lattice_i/j/k do not name every lattice point exactly once")


def _set_inputs(mod: bpy.types.Modifier, values: dict) -> None:
    """Write modifier inputs by their group socket names."""
    for name, value in values.items():
        set_input_value(mod, name, value)
    mod.id_data.update_tag()


def object_box(obj: bpy.types.Object, cage: bpy.types.Object, box: core.Box) -> core.Box:
    """The cage-space box expressed in `obj`'s local space (an affine map: axes may rotate and shear)."""
    rel = np.array(obj.matrix_world.inverted() @ cage.matrix_world)
    return core.Box(rel[:3, :3] @ box.origin + rel[:3, 3], (rel[:3, :3] @ box.axes.T).T)


def add_ffd_modifier(obj: bpy.types.Object, cage: bpy.types.Object, factor: float = 1.0,
                     extend: bool = False) -> bpy.types.Modifier:
    """Add (or refresh) the "KeyAnim FFD" NODES modifier on obj, driven by an FFD cage."""
    box, degrees = cage_box(cage)
    check_cage(cage, degrees)
    local = object_box(obj, cage, box)
    mod = obj.modifiers.get(FFD_MODIFIER) or obj.modifiers.new(FFD_MODIFIER, "NODES")
    if not _current(mod, ffd_group_name(degrees)):
        mod.node_group = _own_copy(ffd_group(degrees), ffd_group_name(degrees))
    values = {"Cage": cage, "Factor": float(factor), "Extend": bool(extend), "Origin": local.origin.tolist()}
    values.update({f"Axis {a}": local.axes[i].tolist() for i, a in enumerate("STU")})
    _set_inputs(mod, values)
    return mod


def read_ffd_box(mod: bpy.types.Modifier) -> core.Box:
    """The rest box (object space) a "KeyAnim FFD" modifier uses."""
    get = lambda name: np.array(input_value(mod, name), dtype=np.float64)  # noqa: E731
    return core.Box(get("Origin"), np.stack([get(f"Axis {a}") for a in "STU"]))


def new_effd_cage(name: str, lattice: core.CellLattice, matrix, collection) -> bpy.types.Object:
    """An EFFD cage at the lattice's rest points (cage space) with edges along each cell's grid lines."""
    edges = set()
    for cell in lattice.cells:
        for a in range(3):
            grid = np.moveaxis(cell, a, 0)
            for e in zip(grid[:-1].ravel(), grid[1:].ravel()):
                if e[0] != e[1]:
                    edges.add(tuple(sorted(map(int, e))))
    cage = new_cage(name, lattice.points, np.array(sorted(edges)), matrix, collection)
    cage.data.attributes.new(LATTICE_INDEX_ATTRIBUTE, "INT", "POINT").data.foreach_set(
        "value", np.arange(len(lattice.points), dtype=np.int32))
    cage["keyanim_effd"] = {"kind": lattice.kind, "degrees": list(lattice.degrees), "sectors": lattice.sectors,
                            "cells": lattice.cells.ravel().tolist()}
    return cage


def effd_cage_order(cage: bpy.types.Object, count: int) -> np.ndarray:
    """Each EFFD cage vertex's lattice index (lattice_index attribute); ValueError unless a permutation of 0..count-1."""
    layer = cage.data.attributes.get(LATTICE_INDEX_ATTRIBUTE)
    if layer is None or layer.domain != "POINT" or layer.data_type != "INT":
        raise ValueError(f"cage {cage.name!r} lacks the integer point attribute {LATTICE_INDEX_ATTRIBUTE!r} "
                         "(made before KeyAnim stored it: add a new EFFD)")
    vertices = len(cage.data.vertices)
    if vertices != count:
        raise ValueError(f"cage {cage.name!r} has {vertices} vertices, its lattice needs {count}")
    order = np.empty(vertices, dtype=np.int32)
    layer.data.foreach_get("value", order)
    if not np.array_equal(np.sort(order), np.arange(count)):
        raise ValueError(f"cage {cage.name!r}: {LATTICE_INDEX_ATTRIBUTE} does not name every lattice point "
                         "exactly once")
    return order.astype(np.int64)


def in_lattice_order(values: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Per-vertex rows rearranged so that row p belongs to lattice point p."""
    out = np.empty_like(values)
    out[order] = values
    return out


def cage_lattice(cage: bpy.types.Object) -> core.CellLattice:
    """The EFFD lattice of a cage: layout from its recipe, rest points (lattice order) from its rest attribute."""
    recipe = cage.get("keyanim_effd")
    if recipe is None or cage.type != "MESH":
        raise ValueError(f"{cage.name!r} is not a KeyAnim EFFD cage (no keyanim_effd recipe)")
    degrees = tuple(int(d) for d in recipe["degrees"])
    cells = np.array(recipe["cells"], dtype=np.int64).reshape((-1,) + tuple(d + 1 for d in degrees))
    layer = cage.data.attributes.get(REST_ATTRIBUTE)
    if layer is None:
        raise ValueError(f"cage {cage.name!r} lacks its {REST_ATTRIBUTE!r} attribute")
    order = effd_cage_order(cage, int(cells.max()) + 1)
    rest = np.empty(len(order) * 3, dtype=np.float32)
    layer.data.foreach_get("vector", rest)
    rest = in_lattice_order(rest.reshape(-1, 3).astype(np.float64), order)
    return core.CellLattice(str(recipe["kind"]), rest, cells, degrees, int(recipe["sectors"]))


def effd_cage_control(cage: bpy.types.Object) -> np.ndarray:
    """The EFFD cage's current vertex positions (cage space) in lattice order."""
    co = cage_positions(cage)
    return in_lattice_order(co, effd_cage_order(cage, len(co)))


def rest_signature(obj: bpy.types.Object) -> dict:
    """Vertex count and a CRC-32 of the float32 rest positions of obj's mesh (what EFFD coordinates are for).

    Read through the 'position' attribute: 3.5 ms for a million vertices (vertices.co takes 28 ms),
    cheap enough for a panel's poll.
    """
    co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.attributes["position"].data.foreach_get("vector", co)
    return {"count": len(obj.data.vertices), "crc32": f"{zlib.crc32(memoryview(co)):08x}"}  # ID ints are 32-bit


def effd_stale(obj: bpy.types.Object) -> str:
    """Why obj's stored EFFD coordinates no longer fit its mesh ('' if they do, or if it has none)."""
    stored = obj.data.get(REST_SIGNATURE) if obj.type == "MESH" else None
    if stored is None:
        return ""
    now = rest_signature(obj)
    if int(stored["count"]) != now["count"]:
        return f"the mesh has {now['count']} vertices, the EFFD coordinates are for {int(stored['count'])}"
    if str(stored["crc32"]) != now["crc32"]:
        return "the mesh's rest positions changed since the EFFD coordinates were computed"
    return ""


def store_effd_coordinates(obj: bpy.types.Object, coords: core.EffdCoordinates) -> None:
    """Write the per-vertex cell and (s, t, u) attributes that the EFFD group reads."""
    mesh = obj.data
    for name in (CELL_ATTRIBUTE, STU_ATTRIBUTE):
        if mesh.attributes.get(name) is not None:
            mesh.attributes.remove(mesh.attributes[name])
    cell = np.where(coords.converged, coords.cell, -1).astype(np.int32)
    mesh.attributes.new(CELL_ATTRIBUTE, "INT", "POINT").data.foreach_set("value", cell)
    mesh.attributes.new(STU_ATTRIBUTE, "FLOAT_VECTOR", "POINT").data.foreach_set(
        "vector", coords.stu.astype(np.float32).ravel())
    mesh[REST_SIGNATURE] = rest_signature(obj)


def add_effd_modifier(obj: bpy.types.Object, cage: bpy.types.Object, lattice: core.CellLattice,
                      factor: float = 1.0) -> bpy.types.Modifier:
    """Add (or refresh) the "KeyAnim EFFD" NODES modifier on obj (coordinates must be stored first)."""
    mod = obj.modifiers.get(EFFD_MODIFIER) or obj.modifiers.new(EFFD_MODIFIER, "NODES")
    name = effd_group_name(lattice.kind, lattice.degrees, lattice.sectors)
    if not _current(mod, name):
        mod.node_group = _own_copy(effd_group(lattice), name)
    _set_inputs(mod, {"Cage": cage, "Factor": float(factor)})
    return mod


def mesh_positions(obj: bpy.types.Object, space: bpy.types.Object | None = None) -> np.ndarray:
    """Vertex positions of obj's mesh data, in obj's space or in `space`'s local space."""
    co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", co)
    pts = co.reshape(-1, 3).astype(np.float64)
    if space is None or space is obj:
        return pts
    rel = np.array(space.matrix_world.inverted() @ obj.matrix_world)
    return pts @ rel[:3, :3].T + rel[:3, 3]


def ffd_modifiers(obj: bpy.types.Object) -> list[bpy.types.Modifier]:
    """The KeyAnim FFD/EFFD modifiers on obj."""
    return [m for m in obj.modifiers if m.type == "NODES" and m.node_group is not None
            and m.node_group.get(GROUP_KEY) is not None]


def remove_ffd(obj: bpy.types.Object) -> set[bpy.types.Object]:
    """Remove obj's KeyAnim FFD/EFFD modifiers, their groups and the EFFD attributes; return their cages."""
    cages = set()
    for mod in ffd_modifiers(obj):
        tree = mod.node_group
        try:
            cage = input_value(mod, "Cage")
        except KeyError:
            cage = None
        if cage is not None:
            cages.add(cage)
        obj.modifiers.remove(mod)
        if tree.users == 0:
            bpy.data.node_groups.remove(tree)
    for name in (CELL_ATTRIBUTE, STU_ATTRIBUTE):
        if obj.type == "MESH" and obj.data.attributes.get(name) is not None:
            obj.data.attributes.remove(obj.data.attributes[name])
    if obj.type == "MESH" and REST_SIGNATURE in obj.data:
        del obj.data[REST_SIGNATURE]
    return cages


def delete_unused_cages(cages: set[bpy.types.Object]) -> int:
    """Delete the cages that no KeyAnim modifier reads any more; return how many."""
    used = set()
    for obj in bpy.data.objects:
        for mod in ffd_modifiers(obj):
            try:
                used.add(input_value(mod, "Cage"))
            except KeyError:
                pass
    deleted = 0
    for cage in cages - used:
        mesh = cage.data
        bpy.data.objects.remove(cage)
        if mesh is not None and mesh.users == 0:
            bpy.data.meshes.remove(mesh)
        deleted += 1
    return deleted

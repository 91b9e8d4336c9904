"""Geometry-node groups "KeyAnim FFD" and "KeyAnim EFFD", and the mesh cages that drive them.

The FFD cage is a mesh object with integer point attributes lattice_i/j/k (created in lattice
order, first axis fastest); the group finds each control point by these attributes, so reordering
the vertices does no harm, and a cage without them switches the deformation off. The rest box is
kept apart from the cage, as modifier inputs in the deformed object's space; the group evaluates
the Bernstein sum of the cage's displacements in a repeat zone over the (i, j) rows with the k
terms unrolled, about (l+1)(m+1)(n+2) vector multiply-adds per point. The EFFD group reads the local coordinates that
the core's Newton inversion stored on the object (attributes keyanim_effd_cell, keyanim_effd_stu)
and the cage's rest attribute.
"""

from __future__ import annotations

from math import comb
from typing import Sequence

import bpy
import numpy as np

from ..core import ffd as core
from .nodes_barr import PROFILE_NODE
from .nodetree import Builder, add_input, input_identifier, new_modifier_tree

FFD_MODIFIER = "KeyAnim FFD"
EFFD_MODIFIER = "KeyAnim EFFD"
INDEX_ATTRIBUTES = ("lattice_i", "lattice_j", "lattice_k")
REST_ATTRIBUTE = "keyanim_rest"
CELL_ATTRIBUTE = "keyanim_effd_cell"
STU_ATTRIBUTE = "keyanim_effd_stu"
GROUP_KEY = "keyanim_ffd_group"  # custom property: which layout a group was built for
GN_FACE_TOLERANCE = 1e-5  # float32 projection noise is ~1e-7 of the box; keep faces inside

Socket = bpy.types.NodeSocket


def ffd_group_name(degrees: Sequence[int]) -> str:
    """Name of the FFD group for one resolution, e.g. 'KeyAnim FFD 4x4x4'."""
    return f"{FFD_MODIFIER} " + "x".join(str(d + 1) for d in degrees)


def _common_inputs(tree: bpy.types.NodeTree) -> None:
    """Cage, Factor and the optional factor curve over w, shared by FFD and EFFD."""
    add_input(tree, "Cage", "NodeSocketObject", description="Mesh cage whose vertex order is the lattice index")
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
    return b.node("ShaderNodeCombineXYZ", {0: value, 1: value, 2: value}).outputs[0]


def _factor(b: Builder, w: Socket, enabled: Socket) -> Socket:
    """Factor times (Use W Curve ? FloatCurve(w) : 1), times the cage-is-valid flag."""
    curve = b.node("ShaderNodeFloatCurve", {0: 1.0, 1: w}, name=PROFILE_NODE, label="Factor curve f_w(w)")
    shaped = b.switch("FLOAT", b.inp("Use W Curve"), 1.0, curve.outputs[0])
    return b.math("MULTIPLY", b.math("MULTIPLY", b.inp("Factor"), shaped), enabled)


def _cage(b: Builder, count: int) -> tuple[Socket, Socket]:
    """The cage geometry in the object's space and a 1/0 flag: does it have `count` points."""
    info = b.node("GeometryNodeObjectInfo", {"Object": b.inp("Cage")}, transform_space="RELATIVE")
    size = b.node("GeometryNodeAttributeDomainSize", {0: info.outputs["Geometry"]}, component="MESH")
    ok = b.node("FunctionNodeCompare", {2: size.outputs["Point Count"], 3: count}, data_type="INT",
                operation="EQUAL")
    return info.outputs["Geometry"], b.switch("FLOAT", ok.outputs[0], 0.0, 1.0)


def _named(b: Builder, name: str, data_type: str) -> Socket:
    """A Named Attribute field."""
    node = b.node("GeometryNodeInputNamedAttribute", {"Name": name}, data_type=data_type)
    return node.outputs["Attribute"]


def _sample(b: Builder, geometry: Socket, value: Socket, index: Socket | int) -> Socket:
    """Sample Index of a vector field on the cage's points (a field: evaluated once per point)."""
    node = b.node("GeometryNodeSampleIndex", {"Geometry": geometry, "Value": value, "Index": index},
                  data_type="FLOAT_VECTOR", domain="POINT")
    return node.outputs[0]


def _cage_value(b: Builder, geometry: Socket, value: Socket, key: Socket, index: "int | Socket") -> Socket:
    """The value of a vector field at the cage point whose lattice index `key` is `index`, as a single value.

    Attribute Statistic over that one point: found by its stored lattice index, not its vertex
    order, and computed once on the cage (a Sample Index with a constant index is still a
    per-point field, about 1.5 ms per node on a million points).
    """
    pick = b.node("FunctionNodeCompare", {0: key, 1: index if isinstance(index, Socket) else float(index),
                                          "Epsilon": 0.25}, data_type="FLOAT",
                  operation="EQUAL")
    stat = b.node("GeometryNodeAttributeStatistic", {0: geometry, 1: pick.outputs[0]},
                  data_type="FLOAT_VECTOR", domain="POINT")
    b.set(_typed(stat.inputs, "Attribute", "VECTOR"), value)
    return _typed(stat.outputs, "Mean", "VECTOR")


def _lattice_key(b: Builder, degrees: Sequence[int]) -> Socket:
    """Each cage point's lattice index i + (l+1)(j + (m+1)k) from its lattice_i/j/k attributes (float)."""
    i, j, k = (_named(b, name, "INT") for name in INDEX_ATTRIBUTES)
    inner = b.math("MULTIPLY_ADD", k, float(degrees[1] + 1), j)
    return b.math("MULTIPLY_ADD", inner, float(degrees[0] + 1), i)


def _keys_valid(b: Builder, geometry: Socket, key: Socket, count: int, valid: Socket) -> Socket:
    """1 when the cage's lattice indices run over 0..count-1 (min, max and sum agree), times `valid`."""
    stat = b.node("GeometryNodeAttributeStatistic", {0: geometry}, data_type="FLOAT", domain="POINT")
    b.set(_typed(stat.inputs, "Attribute", "VALUE"), key)
    checks = [(_typed(stat.outputs, "Min", "VALUE"), 0.0), (_typed(stat.outputs, "Max", "VALUE"), count - 1.0),
              (_typed(stat.outputs, "Sum", "VALUE"), count * (count - 1) / 2.0)]
    for socket, expected in checks:
        same = b.node("FunctionNodeCompare", {0: socket, 1: expected, "Epsilon": 0.25}, data_type="FLOAT",
                      operation="EQUAL")
        valid = b.math("MULTIPLY", valid, b.switch("FLOAT", same.outputs[0], 0.0, 1.0))
    return valid


def _typed(sockets, name: str, socket_type: str) -> Socket:
    """The socket called `name` of `socket_type` (4.3 nodes keep one socket per data type)."""
    return next(s for s in sockets if s.name == name and s.type == socket_type)


def _finish(b: Builder, offset: Socket, weight: Socket) -> None:
    """Set Position with Offset = weight * offset, then the group output."""
    moved = b.vmath("SCALE", offset, scale=weight)
    setpos = b.node("GeometryNodeSetPosition", {"Geometry": b.inp("Geometry"), "Offset": moved})
    b.output(setpos.outputs[0])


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
    b.set(node.inputs["Index"], index)
    for item, field in enumerate(fields):
        b.set(node.inputs[item + 1], field)
    return node.outputs[0]


def _row_repeat(b: Builder, l: int, m: int) -> tuple:
    """A repeat zone over the (l+1)(m+1) lattice rows: its input and output nodes, the row index and i, j."""
    start, end = b.node("GeometryNodeRepeatInput"), b.node("GeometryNodeRepeatOutput")
    start.pair_with_output(end)
    end.repeat_items.new("VECTOR", "Offset")
    start.inputs["Iterations"].default_value = (l + 1) * (m + 1)
    row = start.outputs["Iteration"]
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
    b.set(end.inputs["Offset"], b.vmath("MULTIPLY_ADD", acc, _as_vector(b, weight), start.outputs["Offset"]))
    return end.outputs["Offset"]


def ffd_group(degrees: Sequence[int]) -> bpy.types.NodeTree:
    """The FFD template group for one lattice resolution (hidden name, kept in the file), built on first use."""
    l, m, n = core.lattice_shape(tuple(degrees))
    l, m, n = l - 1, m - 1, n - 1
    name = "." + ffd_group_name((l, m, n)) + " template"
    tree = bpy.data.node_groups.get(name)
    if tree is not None:
        return tree
    tree = new_modifier_tree(name)
    tree[GROUP_KEY] = ffd_group_name((l, m, n))
    tree.use_fake_user = True  # kept in the file: copies for further modifiers take milliseconds
    _common_inputs(tree)
    add_input(tree, "Extend", "NodeSocketBool", False, "Move points outside the box with the nearest face")
    add_input(tree, "Origin", "NodeSocketVector", (0.0, 0.0, 0.0), "Rest box corner (object space)")
    for axis, default in zip("STU", np.eye(3)):
        add_input(tree, f"Axis {axis}", "NodeSocketVector", tuple(default), f"Rest box edge {axis} (object space)")
    b = Builder(tree)
    origin, axes = b.inp("Origin"), [b.inp(f"Axis {a}") for a in "STU"]
    count = (l + 1) * (m + 1) * (n + 1)
    geometry, valid = _cage(b, count)
    key = _lattice_key(b, (l, m, n))
    valid = _keys_valid(b, geometry, key, count, valid)
    # rest lattice point of each cage vertex from its stored indices: O + i/l S + j/m T + k/n U
    rest = origin
    for name_, axis, deg in zip(INDEX_ATTRIBUTES, axes, (l, m, n)):
        frac = b.math("DIVIDE", _named(b, name_, "INT"), float(deg))
        rest = b.vmath("MULTIPLY_ADD", axis, _as_vector(b, frac), rest)
    delta = b.vmath("SUBTRACT", b.node("GeometryNodeInputPosition").outputs[0], rest)
    # local coordinates by the course's projection; dual vectors are single values
    rel = b.vmath("SUBTRACT", b.node("GeometryNodeInputPosition").outputs[0], origin)
    coords, raw = [], []
    for a in range(3):
        normal = b.vmath("CROSS_PRODUCT", axes[(a + 1) % 3], axes[(a + 2) % 3])
        dual = b.vmath("SCALE", normal, scale=b.math("DIVIDE", 1.0, b.vmath("DOT_PRODUCT", normal, axes[a])))
        x = b.vmath("DOT_PRODUCT", rel, dual)
        raw.append(x)
        coords.append(b.node("ShaderNodeClamp", {"Value": x, "Min": 0.0, "Max": 1.0}).outputs[0])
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


def effd_group(lattice: core.CellLattice) -> bpy.types.NodeTree:
    """The EFFD template group for one layout: the Bernstein sum over the point's cell, rows in a repeat zone."""
    l, m, n = lattice.degrees
    name = "." + effd_group_name(lattice.kind, lattice.degrees, lattice.sectors) + " template"
    tree = bpy.data.node_groups.get(name)
    if tree is not None:
        return tree
    tree = new_modifier_tree(name)
    tree[GROUP_KEY] = effd_group_name(lattice.kind, lattice.degrees, lattice.sectors)
    tree.use_fake_user = True
    _common_inputs(tree)
    b = Builder(tree)
    info = b.node("GeometryNodeObjectInfo", {"Object": b.inp("Cage")}, transform_space="RELATIVE")
    geometry = info.outputs["Geometry"]
    size = b.node("GeometryNodeAttributeDomainSize", {0: geometry}, component="MESH")
    ok = b.node("FunctionNodeCompare", {2: size.outputs["Point Count"], 3: len(lattice.points)},
                data_type="INT", operation="EQUAL")
    valid = b.switch("FLOAT", ok.outputs[0], 0.0, 1.0)
    # rest points are stored in the cage's own space: carry them into the object's space like positions
    rest = _named(b, REST_ATTRIBUTE, "FLOAT_VECTOR")
    scaled = b.vmath("MULTIPLY", rest, info.outputs["Scale"])
    rotated = b.node("FunctionNodeRotateVector", {0: scaled, 1: info.outputs["Rotation"]}).outputs[0]
    rest_obj = b.vmath("ADD", rotated, info.outputs["Location"])
    delta = b.vmath("SUBTRACT", b.node("GeometryNodeInputPosition").outputs[0], rest_obj)
    cell = _named(b, CELL_ATTRIBUTE, "INT")
    stu = b.node("ShaderNodeSeparateXYZ", {0: _named(b, STU_ATTRIBUTE, "FLOAT_VECTOR")})
    coords = [stu.outputs[i] for i in range(3)]
    located = b.math("GREATER_THAN", cell, -0.5)
    weight = b.math("MULTIPLY", _factor(b, coords[2], valid), located)
    bs, bt, bu = (_bernstein(b, x, d) for x, d in zip(coords, (l, m, n)))
    bu_vec = [_as_vector(b, w) for w in bu]
    start, end, _row, i, j = _row_repeat(b, l, m)
    acc = None
    for k, index in enumerate(_effd_row_indices(b, lattice, cell, i, j)):
        d = _sample(b, geometry, delta, index)
        acc = b.vmath("SCALE", d, scale=bu[k]) if acc is None else b.vmath("MULTIPLY_ADD", d, bu_vec[k], acc)
    weight_row = b.math("MULTIPLY", _pick(b, i, bs), _pick(b, j, bt))
    b.set(end.inputs["Offset"], b.vmath("MULTIPLY_ADD", acc, _as_vector(b, weight_row), start.outputs["Offset"]))
    _finish(b, end.outputs["Offset"], weight)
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
        mod[input_identifier(mod.node_group, name)] = value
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
    if mod.node_group is None or mod.node_group.get(GROUP_KEY) != ffd_group_name(degrees):
        mod.node_group = _own_copy(ffd_group(degrees), ffd_group_name(degrees))
    values = {"Cage": cage, "Factor": float(factor), "Extend": bool(extend), "Origin": local.origin.tolist()}
    values.update({f"Axis {a}": local.axes[i].tolist() for i, a in enumerate("STU")})
    _set_inputs(mod, values)
    return mod


def read_ffd_box(mod: bpy.types.Modifier) -> core.Box:
    """The rest box (object space) a "KeyAnim FFD" modifier uses."""
    get = lambda name: np.array(mod[input_identifier(mod.node_group, name)], dtype=np.float64)  # noqa: E731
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
    cage["keyanim_effd"] = {"kind": lattice.kind, "degrees": list(lattice.degrees), "sectors": lattice.sectors,
                            "cells": lattice.cells.ravel().tolist()}
    return cage


def cage_lattice(cage: bpy.types.Object) -> core.CellLattice:
    """The EFFD lattice of a cage: layout from its recipe, rest points from its rest attribute."""
    recipe = cage.get("keyanim_effd")
    if recipe is None or cage.type != "MESH":
        raise ValueError(f"{cage.name!r} is not a KeyAnim EFFD cage (no keyanim_effd recipe)")
    degrees = tuple(int(d) for d in recipe["degrees"])
    cells = np.array(recipe["cells"], dtype=np.int64).reshape((-1,) + tuple(d + 1 for d in degrees))
    layer = cage.data.attributes.get(REST_ATTRIBUTE)
    count = len(cage.data.vertices)
    if layer is None:
        raise ValueError(f"cage {cage.name!r} lacks its {REST_ATTRIBUTE!r} attribute")
    if cells.max() >= count:
        raise ValueError(f"cage {cage.name!r} has {count} vertices, its lattice needs {cells.max() + 1}")
    rest = np.empty(count * 3, dtype=np.float32)
    layer.data.foreach_get("vector", rest)
    return core.CellLattice(str(recipe["kind"]), rest.reshape(-1, 3).astype(np.float64), cells, degrees,
                            int(recipe["sectors"]))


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


def add_effd_modifier(obj: bpy.types.Object, cage: bpy.types.Object, lattice: core.CellLattice,
                      factor: float = 1.0) -> bpy.types.Modifier:
    """Add (or refresh) the "KeyAnim EFFD" NODES modifier on obj (coordinates must be stored first)."""
    mod = obj.modifiers.get(EFFD_MODIFIER) or obj.modifiers.new(EFFD_MODIFIER, "NODES")
    name = effd_group_name(lattice.kind, lattice.degrees, lattice.sectors)
    if mod.node_group is None or mod.node_group.get(GROUP_KEY) != name:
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
            cage = mod[input_identifier(tree, "Cage")]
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
    return cages


def delete_unused_cages(cages: set[bpy.types.Object]) -> int:
    """Delete the cages that no KeyAnim modifier reads any more; return how many."""
    used = set()
    for obj in bpy.data.objects:
        for mod in ffd_modifiers(obj):
            try:
                used.add(mod[input_identifier(mod.node_group, "Cage")])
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

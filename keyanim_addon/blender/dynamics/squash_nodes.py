"""The "KeyAnim Squash" geometry-nodes modifier: squash and stretch along any direction, volume kept.

An object's own scale can only stretch along its local axes; a squash along the motion (a ball flying
diagonally) needs s along a direction d and 1/√s across it, which Set Position does in the object's
space: p' = c + q/√s + (s - 1/√s)(q·d) d with q = p - c (core.squash.squash_along). Factor s and
Direction d are keyed inputs, so the file plays without KeyAnim.
"""

from __future__ import annotations

import bpy

from ..nodetree import Builder, add_input, new_modifier_tree

GROUP_NAME = "KeyAnim Squash"
MODIFIER_NAME = "KeyAnim Squash"
KIND_PROPERTY = "keyanim_squash"


def build_group() -> bpy.types.NodeTree:
    """A new "KeyAnim Squash" node group: Factor, Direction and Pivot (object space) in, geometry out."""
    tree = new_modifier_tree(GROUP_NAME)
    tree[KIND_PROPERTY] = True
    add_input(tree, "Factor", "NodeSocketFloat", 1.0, "s along Direction, 1/√s across it (volume kept)",
              min_value=1e-4, max_value=1e4)
    add_input(tree, "Direction", "NodeSocketVector", (0.0, 0.0, 1.0), "Stretch direction in object space "
              "(normalized here; keyed from the motion by keyanim.squash_stretch)")
    add_input(tree, "Pivot", "NodeSocketVector", (0.0, 0.0, 0.0), "Point that stays in place (object space)",
              subtype="TRANSLATION")
    b = Builder(tree)
    s = b.inp("Factor")
    d = b.vmath("NORMALIZE", b.inp("Direction"))
    q = b.vmath("SUBTRACT", b.result("GeometryNodeInputPosition", "Position"), b.inp("Pivot"))
    across = b.math("POWER", s, -0.5)
    along = b.math("MULTIPLY", b.math("SUBTRACT", s, across), b.vmath("DOT_PRODUCT", q, d))
    moved = b.vmath("ADD", b.vmath("ADD", b.vmath("SCALE", q, scale=across), b.vmath("SCALE", d, scale=along)),
                    b.inp("Pivot"))
    b.output(b.result("GeometryNodeSetPosition", "Geometry", {"Geometry": b.inp("Geometry"), "Position": moved}))
    b.arrange()
    return tree


def group() -> bpy.types.NodeTree:
    """The file's "KeyAnim Squash" group, built on first use (a renamed or edited copy is not reused)."""
    for tree in bpy.data.node_groups:
        if tree.get(KIND_PROPERTY) and tree.name.startswith(GROUP_NAME):
            return tree
    return build_group()


def ensure_modifier(obj: bpy.types.Object) -> bpy.types.Modifier:
    """The object's "KeyAnim Squash" modifier, added last in the stack if it has none."""
    modifier = obj.modifiers.get(MODIFIER_NAME)
    if modifier is None or modifier.type != "NODES":
        modifier = obj.modifiers.new(MODIFIER_NAME, "NODES")
        modifier.node_group = group()
    return modifier

"""Small helpers to build geometry-node groups from Python, identically on Blender 4.3 and 5.x.

Sockets are addressed by name or identifier through `compat.socket`, never by position (Blender 5.2
changed the sockets of some nodes); a value that is a `NodeSocket` is linked, anything else is written
to the input's `default_value`.
"""

from __future__ import annotations

from typing import Any, Mapping, Optional, Union

import bpy

from . import compat

Input = Union[bpy.types.NodeSocket, float, int, bool, tuple, None]


def new_modifier_tree(name: str) -> bpy.types.NodeTree:
    """A new, empty geometry-node group usable as a NODES modifier, with Geometry in and out."""
    tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
    tree.is_modifier = True
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    return tree


def add_input(tree: bpy.types.NodeTree, name: str, socket_type: str, default: Any = None,
              description: str = "", parent: Optional[bpy.types.NodeTreeInterfacePanel] = None,
              **props: Any) -> bpy.types.NodeTreeInterfaceSocket:
    """A group input socket with its default and extra properties (min_value, subtype, force_non_field...)."""
    kwargs = {"parent": parent} if parent is not None else {}
    item = tree.interface.new_socket(name, description=description, in_out="INPUT", socket_type=socket_type,
                                     **kwargs)
    for key, value in props.items():
        setattr(item, key, value)
    if default is not None:
        item.default_value = default
    return item


def input_identifier(tree: bpy.types.NodeTree, name: str) -> str:
    """The identifier of the group input `name` (the key of its value on a NODES modifier)."""
    for item in tree.interface.items_tree:
        if item.item_type == "SOCKET" and item.in_out == "INPUT" and item.name == name:
            return item.identifier
    raise KeyError(f"node group {tree.name!r} has no input {name!r}")


def input_path(modifier: bpy.types.Modifier, name: str) -> str:
    """The data path (on the object) of a NODES modifier's group input `name`, for keying it."""
    return compat.modifier_input_path(modifier, input_identifier(modifier.node_group, name))


def input_value(modifier: bpy.types.Modifier, name: str) -> Any:
    """The value of a NODES modifier's group input `name` (an object, a float, a vector...)."""
    return compat.modifier_input(modifier, input_identifier(modifier.node_group, name))


def input_prop(modifier: bpy.types.Modifier, name: str) -> tuple[Any, str]:
    """(data, property) for `UILayout.prop` to draw a NODES modifier's group input `name`."""
    return compat.modifier_input_prop(modifier, input_identifier(modifier.node_group, name))


def set_input_value(modifier: bpy.types.Modifier, name: str, value: Any) -> None:
    """Write a NODES modifier's group input `name` (not a menu: compat.set_modifier_menu)."""
    compat.set_modifier_input(modifier, input_identifier(modifier.node_group, name), value)


class Builder:
    """Adds nodes left to right and links or sets their inputs."""

    def __init__(self, tree: bpy.types.NodeTree) -> None:
        self.tree = tree
        self._x = 0.0
        self.group_input = self.node("NodeGroupInput")
        self.group_output = None

    def node(self, idname: str, inputs: Optional[Mapping[str, Input]] = None, **props: Any
             ) -> bpy.types.Node:
        """A new node with properties `props` (set first: they can change the sockets) and `inputs`
        ({socket name or identifier: value})."""
        node = self.tree.nodes.new(idname)
        for key, value in props.items():
            setattr(node, key, value)
        node.location = (self._x, 0.0)
        self._x += 200.0
        for key, value in (inputs or {}).items():
            if value is not None:
                self.set(compat.socket(node, key), value)
        return node

    def result(self, idname: str, output: str, inputs: Optional[Mapping[str, Input]] = None, **props: Any
               ) -> bpy.types.NodeSocket:
        """The output `output` (name or identifier) of a new node made as by `node`."""
        return compat.socket(self.node(idname, inputs, **props), output, out=True)

    def set(self, socket: bpy.types.NodeSocket, value: Input) -> None:
        """Link `value` into `socket` if it is a socket, else write it as the socket's default."""
        if value is None:
            return
        if isinstance(value, bpy.types.NodeSocket):
            self.tree.links.new(value, socket)
        else:
            socket.default_value = value

    def inp(self, name: str) -> bpy.types.NodeSocket:
        """The Group Input node's output for the group input `name`."""
        return compat.socket(self.group_input, name, out=True)

    def math(self, operation: str, a: Input, b: Input = None, c: Input = None) -> bpy.types.NodeSocket:
        """A float Math node's result."""
        return self.result("ShaderNodeMath", "Value", {"Value": a, "Value_001": b, "Value_002": c},
                           operation=operation)

    def vmath(self, operation: str, a: Input, b: Input = None, c: Input = None, scale: Input = None
              ) -> bpy.types.NodeSocket:
        """A Vector Math node's vector result (or its value for DOT_PRODUCT and LENGTH)."""
        output = "Value" if operation in {"DOT_PRODUCT", "LENGTH", "DISTANCE"} else "Vector"
        return self.result("ShaderNodeVectorMath", output,
                           {"Vector": a, "Vector_001": b, "Vector_002": c, "Scale": scale}, operation=operation)

    def switch(self, input_type: str, condition: Input, false: Input, true: Input) -> bpy.types.NodeSocket:
        """A Switch node's output: lazy, only the chosen branch is evaluated when `condition` is a single value."""
        node = self.node("GeometryNodeSwitch", input_type=input_type)
        for name, value in (("Switch", condition), ("False", false), ("True", true)):
            self.set(compat.socket(node, name), value)
        return compat.socket(node, "Output", out=True)

    def arrange(self, dx: float = 220.0, dy: float = 190.0) -> None:
        """Lay the nodes out in columns by their longest link path from the inputs, for reading the graph."""
        depth = {node: 0 for node in self.tree.nodes}
        for _ in range(len(depth)):
            changed = False
            for link in self.tree.links:
                if depth[link.to_node] < depth[link.from_node] + 1:
                    depth[link.to_node] = depth[link.from_node] + 1
                    changed = True
            if not changed:
                break
        rows: dict[int, int] = {}
        for node in self.tree.nodes:
            column = depth[node]
            node.location = (column * dx, -rows.get(column, 0) * dy)
            rows[column] = rows.get(column, 0) + 1

    def output(self, geometry: bpy.types.NodeSocket, name: str = "Geometry") -> bpy.types.Node:
        """The Group Output node, its output `name` fed with `geometry`."""
        self.group_output = self.node("NodeGroupOutput", {name: geometry})
        return self.group_output

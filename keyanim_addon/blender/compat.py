"""Every difference between Blender 4.3, 4.4+ (layered actions) and 5.x (compositor API), in one place.

Animation: 4.3 keeps F-curves on `Action.fcurves`; 4.4+ keeps them in a channelbag per action slot
(`Action.fcurves` is a legacy proxy in 4.4/4.5 and gone in 5.0). Compositor: up to 4.5 the scene owns
`scene.node_tree` with a Composite node; 5.0 assigns a `CompositorNodeTree` group to
`scene.compositing_node_group` and outputs through a Group Output node.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Iterable, Optional

import bpy

VERSION: tuple[int, int, int] = tuple(bpy.app.version)  # type: ignore[assignment]

LAYERED_ACTIONS: bool = VERSION >= (4, 4, 0)
COMPOSITOR_NODE_GROUP: bool = "compositing_node_group" in bpy.types.Scene.bl_rna.properties


def _channelbag(anim_data, create: bool):
    """The channelbag of the action slot that `anim_data` uses (4.4+ only): layer 0, strip 0."""
    action, slot = anim_data.action, anim_data.action_slot
    if slot is None:
        if not create:
            return None
        slot = action.slots.new(id_type=anim_data.id_data.id_type, name=anim_data.id_data.name)
        anim_data.action_slot = slot
    if not action.layers or not action.layers[0].strips:
        if not create:
            return None
        layer = action.layers[0] if action.layers else action.layers.new("Layer")
        layer.strips.new(type="KEYFRAME")
    return action.layers[0].strips[0].channelbag(slot, ensure=create)


def ensure_action(id_data: bpy.types.ID, name: Optional[str] = None) -> bpy.types.Action:
    """The action animating `id_data`, created (with a slot on 4.4+) if it has none."""
    anim_data = id_data.animation_data or id_data.animation_data_create()
    if anim_data.action is None:
        anim_data.action = bpy.data.actions.new(name or f"{id_data.name}Action")
    if LAYERED_ACTIONS and anim_data.action_slot is None:
        _channelbag(anim_data, create=True)
    return anim_data.action


def fcurves(id_data: bpy.types.ID, create: bool = False):
    """The F-curve collection that animates `id_data` (empty tuple if it has no action and not `create`)."""
    anim_data = id_data.animation_data
    if anim_data is None or anim_data.action is None:
        if not create:
            return ()
        ensure_action(id_data)
        anim_data = id_data.animation_data
    if not LAYERED_ACTIONS:
        return anim_data.action.fcurves
    bag = _channelbag(anim_data, create=create)
    return () if bag is None else bag.fcurves


def find_fcurve(id_data: bpy.types.ID, data_path: str, index: int = 0) -> Optional[bpy.types.FCurve]:
    """The F-curve for `data_path[index]` on `id_data`, or None."""
    curves = fcurves(id_data)
    if not curves:
        return None
    return curves.find(data_path, index=index)


def ensure_fcurve(
    id_data: bpy.types.ID, data_path: str, index: int = 0, group: Optional[str] = None
) -> bpy.types.FCurve:
    """The F-curve for `data_path[index]`, created in the right place for this Blender version."""
    curves = fcurves(id_data, create=True)
    found = curves.find(data_path, index=index)
    if found is not None:
        return found
    fcurve = curves.new(data_path, index=index)
    if group:
        owner = id_data.animation_data.action if not LAYERED_ACTIONS else _channelbag(id_data.animation_data, True)
        fcurve.group = owner.groups.get(group) or owner.groups.new(group)
    return fcurve


def remove_fcurve(id_data: bpy.types.ID, fcurve: bpy.types.FCurve) -> None:
    """Remove one F-curve from the action that animates `id_data`."""
    fcurves(id_data).remove(fcurve)


def action_slot_key(id_data: bpy.types.ID) -> str:
    """A stable name for the part of the action that animates `id_data` (slot identifier on 4.4+)."""
    anim_data = id_data.animation_data
    if LAYERED_ACTIONS and anim_data is not None and anim_data.action_slot is not None:
        return anim_data.action_slot.identifier
    return f"{id_data.id_type}:{id_data.name}"


def iter_animated_ids(ids: Iterable[bpy.types.ID]) -> Iterable[bpy.types.ID]:
    """The IDs among `ids` that have an action."""
    for id_data in ids:
        anim_data = getattr(id_data, "animation_data", None)
        if anim_data is not None and anim_data.action is not None:
            yield id_data


def compositor_tree(scene: bpy.types.Scene, create: bool = True) -> Optional[bpy.types.NodeTree]:
    """The scene's compositor node tree, created and switched on if `create`."""
    if COMPOSITOR_NODE_GROUP:
        tree = scene.compositing_node_group
        if tree is None and create:
            tree = bpy.data.node_groups.new(f"{scene.name} Compositor", "CompositorNodeTree")
            scene.compositing_node_group = tree
        return tree
    if create and not scene.use_nodes:
        scene.use_nodes = True
    return scene.node_tree


def compositor_output_socket(tree: bpy.types.NodeTree) -> bpy.types.NodeSocket:
    """The input socket whose image the render writes: Group Output (5.x) or Composite (4.x)."""
    if COMPOSITOR_NODE_GROUP:
        if not any(item.item_type == "SOCKET" and item.in_out == "OUTPUT" for item in tree.interface.items_tree):
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        node = next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"), None)
        if node is None:
            node = tree.nodes.new("NodeGroupOutput")
            node.location = (400, 0)
        node.is_active_output = True
        return node.inputs[0]
    node = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    if node is None:
        node = tree.nodes.new("CompositorNodeComposite")
        node.location = (400, 0)
    return node.inputs["Image"]



def fcurve_slot_identifiers(action: bpy.types.Action) -> dict[int, str]:
    """F-curve pointer → identifier of the action slot it animates (4.4+; empty on 4.3, which has no slots)."""
    if not LAYERED_ACTIONS:
        return {}
    found = {}
    for layer in action.layers:
        for strip in layer.strips:
            for bag in strip.channelbags:
                for fcurve in bag.fcurves:
                    found[fcurve.as_pointer()] = bag.slot.identifier
    return found


def action_fcurves(action: bpy.types.Action, slot_identifier: str):
    """The F-curves of `action` for one slot (4.4+), or all of its F-curves (4.3, slot ignored)."""
    if not LAYERED_ACTIONS:
        return action.fcurves
    slot = action.slots.get(slot_identifier)
    if slot is None or not action.layers or not action.layers[0].strips:
        return ()
    bag = action.layers[0].strips[0].channelbag(slot)
    return () if bag is None else bag.fcurves


def slot_users(action: bpy.types.Action, slot_identifier: str) -> list[bpy.types.ID]:
    """The IDs animated by one slot of `action` (4.4+), or every ID using `action` (4.3)."""
    if LAYERED_ACTIONS:
        slot = action.slots.get(slot_identifier)
        return list(slot.users()) if slot is not None else []
    found = []
    for name in ("objects", "materials", "node_groups", "shape_keys", "worlds", "scenes", "meshes", "cameras",
                 "lights", "armatures", "curves"):
        for id_data in getattr(bpy.data, name):
            anim_data = getattr(id_data, "animation_data", None)
            if anim_data is not None and anim_data.action == action:
                found.append(id_data)
    return found


@lru_cache(maxsize=None)
def colour_tag_icon(tag: int) -> str:
    """The UI icon of Blender's colour tag 1-9 (red, orange, yellow, green, blue, violet, pink, brown, grey):
    STRIP_COLOR_0n from 4.4 on, SEQUENCE_COLOR_0n in 4.3."""
    icons = bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items
    name = f"STRIP_COLOR_{tag:02d}"
    return name if name in icons else f"SEQUENCE_COLOR_{tag:02d}"

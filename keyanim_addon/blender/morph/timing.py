"""The keys on a morph group node's Warp and Dissolve inputs: written, kept, backed up, restored.

`keyanim.add_image_morph` keys Warp and Dissolve from 0 to 1. On a re-run it re-keys only what it
wrote itself and nobody changed since (it remembers a fingerprint of those keys on the node); an
animation the user made or re-timed (keys moved, a kinegraph applied) is kept, or, when the
operator is told to re-key it, backed up with `keys.backup_keys` first so that
`keyanim.restore_morph_timing` can put it back. F-curves of the node's inputs follow their input
by name when the node's group changes (the data path holds the socket's index).
"""
from __future__ import annotations

import hashlib
import json
from typing import Optional

import bpy

from .. import compat, keys, kinegraph as kinegraph_stack

INPUTS = ("Warp", "Dissolve")
WRITTEN_PROPERTY = "keyanim_timing_written"
BACKUP_PREFIX = "keyanim morph timing|"


def input_paths(node: bpy.types.Node) -> dict[str, str]:
    """Input name → data path of its value, for the inputs a key can animate."""
    return {s.name: s.path_from_id("default_value") for s in node.inputs if hasattr(s, "default_value")}


def _curves(tree: bpy.types.NodeTree) -> list:
    curves = compat.fcurves(tree)
    return list(curves) if curves else []


def _slot(tree: bpy.types.NodeTree, fcurve: bpy.types.FCurve) -> str:
    action = tree.animation_data.action
    return compat.fcurve_slot_identifiers(action).get(fcurve.as_pointer(), "")


def find(tree: bpy.types.NodeTree, node: bpy.types.Node, name: str) -> Optional[bpy.types.FCurve]:
    """The F-curve on the node's input `name` (its first component), or None."""
    if name not in node.inputs or tree.animation_data is None or tree.animation_data.action is None:
        return None
    return compat.find_fcurve(tree, node.inputs[name].path_from_id("default_value"))


def fingerprint(fcurve: bpy.types.FCurve) -> str:
    """Digest of every key field (positions, handles, interpolation, easing, ...) and the modifiers."""
    data = keys.read_keys(fcurve).to_dict()
    data["modifiers"] = [m.type for m in fcurve.modifiers]
    data["extrapolation"] = fcurve.extrapolation
    return hashlib.sha1(json.dumps(data, sort_keys=True).encode()).hexdigest()


def remember(node: bpy.types.Node, name: str, fcurve: bpy.types.FCurve) -> None:
    """Note that the operator wrote these keys (a later run may replace them without asking)."""
    written = dict(node.get(WRITTEN_PROPERTY, {}))
    written[name] = fingerprint(fcurve)
    node[WRITTEN_PROPERTY] = written


def written_by_keyanim(node: bpy.types.Node, name: str, fcurve: bpy.types.FCurve) -> bool:
    """Whether the keys are exactly those the operator wrote last."""
    return node.get(WRITTEN_PROPERTY, {}).get(name) == fingerprint(fcurve)


def backup_name(tree: bpy.types.NodeTree, fcurve: bpy.types.FCurve) -> str:
    """Name of the backup of one input's keys (ID property names are at most 63 characters)."""
    return kinegraph_stack.stack_key(_slot(tree, fcurve), BACKUP_PREFIX + fcurve.data_path, fcurve.array_index)


def back_up(tree: bpy.types.NodeTree, fcurve: bpy.types.FCurve) -> None:
    """Store the keys on the tree's action, replacing an older backup of the same input."""
    action = tree.animation_data.action
    name = backup_name(tree, fcurve)
    store = action.get(keys.BACKUP_PROP)
    if store is not None and name in store:
        del store[name]
    keys.backup_keys(fcurve, action, name)


def has_backup(tree: bpy.types.NodeTree, node: bpy.types.Node, name: str) -> bool:
    fcurve = find(tree, node, name)
    if fcurve is None:
        return False
    store = tree.animation_data.action.get(keys.BACKUP_PROP)
    return store is not None and backup_name(tree, fcurve) in store


def drop(tree: bpy.types.NodeTree, fcurve: bpy.types.FCurve) -> None:
    """Remove an F-curve with its kinegraph stack and that stack's key backup."""
    action = tree.animation_data.action
    kinegraph_stack.remove(action, _slot(tree, fcurve), fcurve, restore=False)
    compat.remove_fcurve(tree, fcurve)


def restore(tree: bpy.types.NodeTree, node: bpy.types.Node, name: str) -> bool:
    """Put back the backed-up keys of input `name` (its kinegraph stack forgotten); False if none."""
    fcurve = find(tree, node, name)
    if fcurve is None:
        return False
    action = tree.animation_data.action
    backup = backup_name(tree, fcurve)
    store = action.get(keys.BACKUP_PROP)
    if store is None or backup not in store:
        return False
    kinegraph_stack.remove(action, _slot(tree, fcurve), fcurve, restore=False)
    keys.restore_keys(fcurve, action, backup)
    written = dict(node.get(WRITTEN_PROPERTY, {}))
    written.pop(name, None)
    node[WRITTEN_PROPERTY] = written
    return True


def _rename_stack(tree: bpy.types.NodeTree, fcurve: bpy.types.FCurve, new_path: str) -> None:
    """Move the F-curve's kinegraph stack and key backups along with a new data path."""
    action = tree.animation_data.action
    slot, index = _slot(tree, fcurve), fcurve.array_index
    store = action.get(keys.BACKUP_PROP)
    for prefix in ("", BACKUP_PREFIX):
        old = kinegraph_stack.stack_key(slot, prefix + fcurve.data_path, index)
        new = kinegraph_stack.stack_key(slot, prefix + new_path, index)
        if store is not None and old in store:
            store[new] = store[old].to_dict()
            del store[old]
    stack = action.keyanim_kinegraphs.get(kinegraph_stack.stack_key(slot, fcurve.data_path, index))
    if stack is not None:
        stack.name = kinegraph_stack.stack_key(slot, new_path, index)
        stack.data_path = new_path


def follow(tree: bpy.types.NodeTree, node: bpy.types.Node, before: dict[str, str]) -> list[str]:
    """After the node's group changed: move the F-curves of its inputs to the inputs of the same
    name (`before` is input_paths from before the change). F-curves of inputs the new group lacks
    are backed up and removed; their names are returned."""
    if tree.animation_data is None or tree.animation_data.action is None:
        return []
    after = input_paths(node)
    by_path = {path: name for name, path in before.items()}
    moves, gone = [], []
    for fcurve in _curves(tree):
        name = by_path.get(fcurve.data_path)
        if name is None:
            continue
        if name in after:
            if after[name] != fcurve.data_path:
                moves.append((fcurve, after[name]))
        else:
            gone.append((name, fcurve))
    for name, fcurve in gone:
        back_up(tree, fcurve)
        drop(tree, fcurve)
    for fcurve, path in moves:                     # two steps: a new path may be another's old one
        _rename_stack(tree, fcurve, path)
        fcurve.data_path = "keyanim_moving|" + path
    for fcurve, path in moves:
        fcurve.data_path = path
    return sorted({name for name, _ in gone})

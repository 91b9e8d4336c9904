"""Image morphing from Python: feature, mesh and dissolve morphs as compositor groups, and their specs."""

from __future__ import annotations

import bpy

from .common import resolve_object

__all__ = ["add_image_morph", "morph_spec"]


def add_image_morph(method: str, source_image: str, target_image: str, **options) -> bpy.types.Node:
    """Run keyanim.add_image_morph (FEATURE, MESH, DISSOLVE; rig= or spec_path=, frames=...); returns the group node."""
    from ..blender import compat

    bpy.ops.keyanim.add_image_morph(method=method, source_image=source_image, target_image=target_image, **options)
    tree = compat.compositor_tree(bpy.context.scene)
    return tree.nodes[f"KeyAnim {dict(FEATURE='Feature Morph', MESH='Mesh Morph', DISSOLVE='Cross Dissolve')[method]}"]


def morph_spec(rig: "str | bpy.types.Object") -> dict:
    """The morph JSON (pixels, origin top-left, y down) of a feature or mesh rig, as scripts/morph.py reads it."""
    from ..blender.morph import rig as morph_rig

    return morph_rig.spec_json(resolve_object(rig))

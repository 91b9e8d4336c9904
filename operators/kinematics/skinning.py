"""Skinning (course section 8): keyanim.envelope_skin skins a mesh to an armature by bone envelopes, as Blender's
own envelopes (quadratic falloff) or as normalized vertex-group weights."""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import EnumProperty, FloatProperty, StringProperty

from ...keyanim_addon.blender import kinematics as armature
from ...keyanim_addon.core.kinematics import skinning
from .. import base

FALLOFF_ITEMS = [
    ("QUADRATIC", "Quadratic (Native Envelopes)", "1 - ((d - r) / D)²: Blender's own bone envelopes deform"),
    ("LINEAR", "Linear (Vertex Groups)", "1 - (d - r) / D, written as normalized vertex-group weights"),
    ("SMOOTH", "Smooth (Vertex Groups)", "smoothstep of 1 - (d - r) / D, written as normalized vertex-group weights"),
    ("NEAREST", "Direct Assignment (Vertex Groups)", "Each vertex wholly to its nearest bone (rigid segments)"),
]


class KEYANIM_OT_envelope_skin(base.RigOperator):
    """Skin a mesh to an armature by bone envelopes: inner radius, falloff distance, normalized weights"""

    bl_idname = "keyanim.envelope_skin"
    bl_label = "Envelope Skin"

    object: StringProperty(name="Mesh", description="Mesh object to deform (empty: the active object)")
    armature: StringProperty(name="Armature", description="Armature object whose bones deform the mesh")
    radius: FloatProperty(name="Radius", default=0.25, min=0.0, description="Inner radius at head and tail, "
                          "as a fraction of each bone's length (weight 1 inside)")
    distance: FloatProperty(name="Falloff", default=0.5, min=0.0, description="Falloff distance beyond the "
                            "inner radius, as a fraction of each bone's length (weight 0 beyond)")
    falloff: EnumProperty(name="Falloff Shape", items=FALLOFF_ITEMS, default="QUADRATIC")

    def execute(self, context: bpy.types.Context) -> set[str]:
        mesh = base.object_or_active(context, self.object)
        if isinstance(mesh, str):
            return self._fail(mesh)
        if mesh.type != "MESH" or not len(mesh.data.vertices):
            return self._fail(f"{mesh.name!r} is not a mesh object with vertices")
        arm = bpy.data.objects.get(self.armature)
        if arm is None or arm.type != "ARMATURE" or not len(arm.data.bones):
            return self._fail(f"no armature object with bones named {self.armature!r}")
        bones, heads, tails = armature.deform_bones(arm)
        if not bones:
            return self._fail(f"{arm.name!r} has no deforming bones")
        lengths = np.linalg.norm(tails - heads, axis=1)
        co = np.empty(3 * len(mesh.data.vertices))
        mesh.data.vertices.foreach_get("co", co)
        to_arm = np.linalg.solve(np.array(arm.matrix_world), np.array(mesh.matrix_world))
        points = co.reshape(-1, 3) @ to_arm[:3, :3].T + to_arm[:3, 3]
        try:
            raw = skinning.nearest_bone_weights(points, heads, tails) if self.falloff == "NEAREST" else \
                skinning.envelope_weights(points, heads, tails, self.radius * lengths, self.radius * lengths,
                                          self.distance * lengths, 1.0, self.falloff)
            weights, used = skinning.normalize(raw)
        except ValueError as exc:
            return self._fail(str(exc))
        if self.falloff == "QUADRATIC":
            armature.set_envelopes(bones, self.radius * lengths, self.distance * lengths)
        else:
            armature.write_vertex_groups(mesh, [b.name for b in bones], weights)
        armature.armature_modifier(mesh, arm, envelopes=self.falloff == "QUADRATIC")
        base.report(self, context, f"{mesh.name!r} skinned to {len(bones)} bones of {arm.name!r}; "
                                 f"{int(used.sum())} of {len(points)} vertices inside an envelope")
        if not used.all():
            base.report(self, context, f"{int((~used).sum())} vertices of {mesh.name!r} lie outside every envelope "
                                     "and will not move: raise Radius or Falloff", "WARNING")
        return {"FINISHED"}


_CLASSES = (KEYANIM_OT_envelope_skin,)

register, unregister = bpy.utils.register_classes_factory(_CLASSES)

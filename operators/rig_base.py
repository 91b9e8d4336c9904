"""The base of the rig and motion operators (operators/rig_*.py): REGISTER and UNDO, and error reporting."""

from __future__ import annotations

import bpy


class RigOperator(bpy.types.Operator):
    """Shared error reporting of the rig and motion operators."""

    bl_options = {"REGISTER", "UNDO"}

    def _fail(self, reason: str) -> set[str]:
        """Report `reason` as an error and cancel."""
        self.report({"ERROR"}, reason)
        return {"CANCELLED"}

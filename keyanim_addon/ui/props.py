"""The settings root `Scene.keyanim`: features hang their own PropertyGroups under it with attach()."""

from __future__ import annotations

import bpy
from bpy.props import PointerProperty, StringProperty
from bpy.types import PropertyGroup


class KeyAnimSettings(PropertyGroup):
    """All KeyAnim settings of a scene; each feature adds a sub-group by attach()."""

    last_report: StringProperty(
        name="Last Report",
        description="What the last KeyAnim operation did, a line per report it made",
        default="",
    )
    last_report_levels: StringProperty(
        name="Last Report Levels",
        description="INFO, WARNING or ERROR for each line of the last report",
        default="",
    )


_attached: list[str] = []


def attach(name: str, group: type[PropertyGroup]) -> None:
    """Add `Scene.keyanim.<name>` for a registered PropertyGroup class (call from a feature's register)."""
    setattr(KeyAnimSettings, name, PointerProperty(type=group))
    _attached.append(name)


def detach(name: str) -> None:
    """Remove what attach() added (call from the feature's unregister, before unregistering the group)."""
    if name in _attached:
        delattr(KeyAnimSettings, name)
        _attached.remove(name)


def settings(context_or_scene) -> KeyAnimSettings:
    """The KeyAnim settings of a scene, given the scene or a context."""
    scene = getattr(context_or_scene, "scene", context_or_scene)
    return scene.keyanim


def register() -> None:
    bpy.utils.register_class(KeyAnimSettings)
    bpy.types.Scene.keyanim = PointerProperty(type=KeyAnimSettings)


def unregister() -> None:
    for name in list(_attached):
        detach(name)
    del bpy.types.Scene.keyanim
    bpy.utils.unregister_class(KeyAnimSettings)

"""The KeyAnim tab in the sidebars of the 3D View, Graph Editor, Dope Sheet and node editors.

Each editor gets one root panel `KEYANIM_PT_<editor>`; features add their panels to the same tab
(mixin `SidebarPanel`), or as sub-panels of a root panel (mixins `View3DPanel`, `NodePanel`).
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Callable, Iterator

import blf
import bpy
from bpy.types import Panel

CATEGORY = "KeyAnim"
REPORT_LINES = 4            # the most lines of the last report a root panel shows ("…" after the cut)
REPORT_FONT_PX = 11         # the UI font's size at UI scale 1, for measuring a report line
REPORT_MARGIN_PX = 76       # what a line cannot use of the region at UI scale 1: the tab strip, the panel's
#                             padding and the icon column (measured on Blender 4.3's sidebar: 206 of 282 px)
SIDEBAR_PX = 290            # Blender's default sidebar width, for drawing without a region (headless)


REPORT_ICONS = {"INFO": "INFO", "WARNING": "ERROR", "ERROR": "CANCEL"}
"""The icon Blender's own report banner gives each report level."""

_reporter: list = [None]
"""The operator that reported last (compared by identity only: it may have finished since)."""


def report(operator: bpy.types.Operator, context: bpy.types.Context, text: str, level: str = "INFO") -> None:
    """Report an operator's outcome to Blender and keep it as what the KeyAnim root panels show: every report
    of one operator run, a line each (an IK bake's summary and its warning), replaced by the next run's."""
    operator.report({level}, text)
    scene = getattr(context, "scene", None)
    if scene is None or not hasattr(scene, "keyanim"):
        return
    settings = scene.keyanim
    if _reporter[0] is operator and settings.last_report:
        settings.last_report += "\n" + text
        settings.last_report_levels += "\n" + level
    else:
        settings.last_report, settings.last_report_levels = text, level
    _reporter[0] = operator


def no_progress(done: int) -> None:
    """A progress callback that shows nothing (the default of the long computations' `step` arguments)."""


@contextmanager
def progress(context: bpy.types.Context, steps: int) -> Iterator[Callable[[int], None]]:
    """Blender's progress indicator over `steps` steps of a long operation (the counter at the mouse cursor; nothing
    without a window manager): yields update(done), and ends the indicator however the operation ends."""
    wm = getattr(context, "window_manager", None)
    if wm is None:
        yield no_progress
        return
    wm.progress_begin(0, steps)
    try:
        yield wm.progress_update
    finally:
        wm.progress_end()


def ui_scale(context: bpy.types.Context) -> float:
    """The interface scale the sidebar is drawn at (Resolution Scale and the display's DPI); 1 when unknown."""
    prefs = getattr(context, "preferences", None)
    if prefs is None:
        return 1.0
    # system.ui_scale is 0 in background mode, where no window has set it
    return float(prefs.system.ui_scale) or float(prefs.view.ui_scale) or 1.0


def region_px(context: bpy.types.Context) -> float:
    """Width at UI scale 1 of the region being drawn (the default sidebar's without one)."""
    region = getattr(context, "region", None)
    return region.width / ui_scale(context) if region is not None and region.width > 0 else SIDEBAR_PX


def report_room(context: bpy.types.Context) -> float:
    """px at UI scale 1 a report line may take in the region being drawn."""
    return max(4 * REPORT_FONT_PX, region_px(context) - REPORT_MARGIN_PX)


def text_px(text: str) -> float:
    """Width of `text` in the UI font at UI scale 1 (blf: the font Blender draws labels with)."""
    blf.size(0, REPORT_FONT_PX)
    return blf.dimensions(0, text)[0]


def wrap_report(text: str, room: float) -> list[str]:
    """`text` split by words into lines no wider than `room` px (a longer word stands alone), at most
    REPORT_LINES of them, the last ending with "…" when the text is cut."""
    lines: list[str] = []
    for word in text.split():
        if lines and text_px(lines[-1] + " " + word) <= room:
            lines[-1] += " " + word
        else:
            lines.append(word)
    if len(lines) > REPORT_LINES:
        lines = lines[:REPORT_LINES]
        while " " in lines[-1] and text_px(lines[-1] + " …") > room:
            lines[-1] = lines[-1].rsplit(" ", 1)[0]
        lines[-1] += " …"
    return lines


def _draw_root(panel: Panel, context: bpy.types.Context) -> None:
    """What every root panel shows: which KeyAnim tools live in this editor, and the last report wrapped to fit."""
    layout = panel.layout
    col = layout.column(align=True)
    for line in panel.keyanim_hint.split("\n"):
        col.label(text=line)
    settings = getattr(context.scene, "keyanim", None)
    if settings is not None and settings.last_report:
        col = layout.column(align=True)
        room = report_room(context)
        levels = settings.last_report_levels.split("\n")
        for k, text in enumerate(settings.last_report.split("\n")):
            icon = REPORT_ICONS.get(levels[k] if k < len(levels) else "INFO", "INFO")
            for i, line in enumerate(wrap_report(text, room)):
                col.label(text=line, icon=icon if i == 0 else "BLANK1")


class SidebarPanel:
    """Mixin of a panel in the KeyAnim tab of an editor's sidebar (the class sets bl_space_type and bl_label)."""

    bl_region_type = "UI"
    bl_category = CATEGORY


class _RootPanel(SidebarPanel):
    bl_label = "KeyAnim"
    keyanim_hint = ""

    def draw(self, context: bpy.types.Context) -> None:
        _draw_root(self, context)


class KEYANIM_PT_view3d(_RootPanel, Panel):
    bl_space_type = "VIEW_3D"
    keyanim_hint = "Paths, rotations and deformers\nfor the active object"


class KEYANIM_PT_graph(_RootPanel, Panel):
    bl_space_type = "GRAPH_EDITOR"
    keyanim_hint = "Kinegraphs for the selected keys\n(also in Key > KeyAnim)"


class KEYANIM_PT_dopesheet(_RootPanel, Panel):
    bl_space_type = "DOPESHEET_EDITOR"
    keyanim_hint = "Kinegraphs for the selected keys"


class KEYANIM_PT_node(_RootPanel, Panel):
    bl_space_type = "NODE_EDITOR"
    keyanim_hint = "Image morphs (compositor)\nand deformers (geometry nodes)"


ROOT_PANELS = {
    "VIEW_3D": KEYANIM_PT_view3d.__name__,
    "GRAPH_EDITOR": KEYANIM_PT_graph.__name__,
    "DOPESHEET_EDITOR": KEYANIM_PT_dopesheet.__name__,
    "NODE_EDITOR": KEYANIM_PT_node.__name__,
}


class View3DPanel(SidebarPanel):
    """Mixin of a sub-panel of the 3D View's KeyAnim panel."""

    bl_space_type = "VIEW_3D"
    bl_parent_id = ROOT_PANELS["VIEW_3D"]


class NodePanel(SidebarPanel):
    """Mixin of a sub-panel of the node editors' KeyAnim panel."""

    bl_space_type = "NODE_EDITOR"
    bl_parent_id = ROOT_PANELS["NODE_EDITOR"]


register, unregister = bpy.utils.register_classes_factory(
    (KEYANIM_PT_view3d, KEYANIM_PT_graph, KEYANIM_PT_dopesheet, KEYANIM_PT_node)
)

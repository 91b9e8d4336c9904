"""Kinegraphs (course section 2): a row of bouncing balls, one per kinegraph kind, keyed identically.

Every ball has the same four keys on location z (up, down, up at uneven spacing); KeyAnim's operator
gives each ball's keys one kinegraph, written as native keys. The summary notes the largest
difference between Blender's evaluation and the core formula, per ball, at 200 subframes per segment,
and kinegraph_kinds.png plots each ball's height: the core formula (orange line) under Blender's
evaluation of the written keys (white dots), in the order of BALLS, left to right, top to bottom.
"""

from __future__ import annotations

from importlib import import_module

import bpy
import numpy as np

FRAMES = (1.0, 40.0, 70.0, 120.0)
HEIGHTS = (0.0, 2.5, 0.0, 2.5)
BALLS = (
    ("HOLD", {}),
    ("LINEAR", {}),
    ("EASE_IN", {"shape": "QUADRATIC"}),
    ("EASE_OUT", {"shape": "SINE"}),
    ("EASE_IN_OUT", {"shape": "DURATION", "ease_in_frames": 8.0, "ease_out_frames": 8.0}),
    ("SPLINE", {"slopes": "AUTO", "tension": 0.0}),
    ("JUMP", {"jump_at": 0.5}),
    ("SKETCHED", {"sketch": [(0.0, 0.0), (0.3, 0.6), (0.5, 0.4), (1.0, 1.0)]}),
)


def _ball(name: str, x: float, collection: bpy.types.Collection, material: bpy.types.Material) -> bpy.types.Object:
    mesh = bpy.data.meshes.new(name)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.28, segments=24, ring_count=12)
    tmp = bpy.context.active_object
    mesh = tmp.data
    mesh.name = name
    for coll in tmp.users_collection:
        coll.objects.unlink(tmp)
    tmp.name = name
    collection.objects.link(tmp)
    tmp.location = (x, 0.0, 0.0)
    mesh.materials.append(material)
    return tmp


def _label(text: str, x: float, collection: bpy.types.Collection) -> None:
    curve = bpy.data.curves.new(f"Label {text}", "FONT")
    curve.body = text.replace("_", " ").title()
    curve.size = 0.16
    curve.align_x = "CENTER"
    label = bpy.data.objects.new(f"Label {text}", curve)
    label.location = (x, 0.0, -0.75)
    label.rotation_euler = (1.5708, 0.0, 0.0)
    collection.objects.link(label)


PANEL = (150, 240)  # height, width in pixels
MARGIN = 12


def _plot(want: np.ndarray, got: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """One RGBA panel: the core curve as a line, Blender's values as dots every 6 pixels, 0/1 levels in grey."""
    h, w = PANEL
    img = np.zeros((h, w, 4), dtype=np.float32)
    img[..., :3], img[..., 3] = 0.1, 1.0
    row = lambda y: np.clip(np.round(MARGIN + (y - lo) / (hi - lo) * (h - 2 * MARGIN)), 0, h - 1).astype(int)  # noqa: E731
    for level in (lo, hi):
        img[row(np.array(level)), :, :3] = 0.3
    cols = np.linspace(0, len(want) - 1, w).astype(int)
    r = row(want[cols])
    prev = np.concatenate([r[:1], r[:-1]])
    yy = np.arange(h)[:, None]
    img[(yy >= np.minimum(r, prev)) & (yy <= np.maximum(r, prev))] = (1.0, 0.55, 0.1, 1.0)
    for c in range(0, w, 6):
        rg = row(got[cols[c]])
        img[max(rg - 1, 0):rg + 2, max(c - 1, 0):c + 2] = (1.0, 1.0, 1.0, 1.0)
    return img


def _save_picture(panels: list[np.ndarray], path) -> None:
    """Panels in a 4 x 2 grid, written as PNG through a Blender image."""
    h, w = PANEL
    grid = np.zeros((2 * h + 3 * 4, 4 * w + 5 * 4, 4), dtype=np.float32)
    grid[..., 3] = 1.0
    for i, panel in enumerate(panels):
        r, c = 1 - i // 4, i % 4  # Blender images start at the bottom row
        grid[4 + r * (h + 4):4 + r * (h + 4) + h, 4 + c * (w + 4):4 + c * (w + 4) + w] = panel
    image = bpy.data.images.new("kinegraph_kinds", grid.shape[1], grid.shape[0], alpha=True)
    image.pixels.foreach_set(grid.ravel())
    image.filepath_raw = str(path)
    image.file_format = "PNG"
    image.save()
    bpy.data.images.remove(image)


def build(demo) -> None:
    collection, origin = demo.slot("kinegraph")
    kg = import_module(demo.api.__name__.rsplit(".", 1)[0] + ".core.kinegraph.graphs")
    material = bpy.data.materials.new("Kinegraph Ball")
    material.diffuse_color = (0.95, 0.5, 0.1, 1.0)
    frames, heights = np.array(FRAMES), np.array(HEIGHTS)
    panels = []
    for i, (kind, kw) in enumerate(BALLS):
        x = origin[0] - 2.45 + 0.7 * i
        ball = _ball(f"Kinegraph {kind}", x, collection, material)
        _label(kind, x, collection)
        for f, z in zip(FRAMES, HEIGHTS):
            ball.location.z = z
            ball.keyframe_insert("location", index=2, frame=f)
        demo.api.apply_kinegraph(ball.name, "location", kind, index=2, **kw)
        fc = next(c for c in demo.api.fcurves(ball) if c.data_path == "location" and c.array_index == 2)
        t = np.concatenate([np.linspace(a, b, 200, endpoint=False) for a, b in zip(FRAMES[:-1], FRAMES[1:])])
        got = demo.api.evaluate(fc, t)
        seg = np.clip(np.searchsorted(frames, t, side="right") - 1, 0, len(frames) - 2)
        T = (t - frames[seg]) / np.diff(frames)[seg]
        if kind == "SPLINE":
            s = kg.auto_slopes(frames, heights)
            want = kg.hermite_values(t, frames[seg], frames[seg + 1], heights[seg], heights[seg + 1], s[seg], s[seg + 1])
        else:
            core_kw = {k: v for k, v in kw.items() if k != "sketch"}
            if "sketch" in kw:
                core_kw["samples"] = tuple(np.array(kw["sketch"]).T)
            want = np.empty_like(t)
            for j in range(len(frames) - 1):
                sel = seg == j
                a = kg.alpha(kind, T[sel], length=frames[j + 1] - frames[j], **core_kw)
                want[sel] = heights[j] + (heights[j + 1] - heights[j]) * a
        near_step = np.zeros_like(t, dtype=bool)
        if kind in ("HOLD", "JUMP"):
            near_step = np.abs(T - (1.0 if kind == "HOLD" else kw["jump_at"])) < 1e-4
        err = np.abs(got - want)[~near_step].max() / (heights.max() - heights.min())
        panels.append(_plot(want, got, heights.min(), heights.max()))
        demo.note(f"kinegraph {kind.lower():12s} {len(fc.keyframe_points):3d} keys, "
                  f"max |Blender - core| = {err:.1e} of the height range")
    _save_picture(panels, demo.output / "kinegraph_kinds.png")
    demo.note(f"kinegraph: wrote {demo.output / 'kinegraph_kinds.png'}")

"""Build a scene from every KeyAnim feature, render a picture of it and save the .blend.

    python scripts/demo.py [--output DIR] [--frame N] [--parts a,b,...]
    blender -b -P scripts/demo.py -- [--output DIR] ...

Each feature adds a part in scripts/demo_parts/<name>.py with `build(demo)`; PARTS lists them.
"""

from __future__ import annotations

import importlib
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _runner  # noqa: E402

PARTS = [
    "stage",
    "barr",
    "kinegraph",
    "rotation",
    "ffd",
]

SPACING = 6.0


@dataclass
class DemoContext:
    """What a demo part gets: the scene, KeyAnim's API, where to put its objects and files."""

    scene: object
    api: object
    output: Path
    frame_end: int = 120
    notes: list[str] = field(default_factory=list)
    _slots: int = 0

    def slot(self, name: str):
        """A new collection for one part and the (x, y, z) spot where its objects go, left to right."""
        import bpy

        collection = bpy.data.collections.new(f"Demo {name}")
        self.scene.collection.children.link(collection)
        origin = (self._slots * SPACING, 0.0, 0.0)
        self._slots += 1
        return collection, origin

    def note(self, text: str) -> None:
        """A line for the demo's summary (measured figures, what the part shows)."""
        self.notes.append(text)
        print(text)


def _frame_camera(demo: DemoContext) -> None:
    """Point the stage camera at everything the parts built."""
    import bpy
    from mathutils import Vector

    corners = [obj.matrix_world @ Vector(c) for obj in demo.scene.objects
               if obj.type in {"MESH", "CURVE", "FONT"} and obj.name != "Floor" for c in obj.bound_box]
    camera = demo.scene.camera
    if not corners or camera is None:
        return
    lo = Vector((min(c.x for c in corners), min(c.y for c in corners), min(c.z for c in corners)))
    hi = Vector((max(c.x for c in corners), max(c.y for c in corners), max(c.z for c in corners)))
    centre = (lo + hi) / 2
    camera.data.type = "ORTHO"
    camera.data.ortho_scale = max(hi.x - lo.x, (hi.z - lo.z) * 16 / 9) * 1.15 + 1.0
    camera.location = centre + Vector((0.0, -30.0, 12.0))
    direction = centre - camera.location
    camera.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()


def main(args: list[str]) -> int:
    parser = _runner.parser(__file__, "Build, render and save the KeyAnim demo scene.")
    parser.add_argument("--output", type=Path, default=Path("out/demo"), help="folder for the .blend and renders")
    parser.add_argument("--frame", type=int, default=None, help="frame to render (default: the middle)")
    parser.add_argument("--parts", default=",".join(PARTS), help="comma-separated demo parts to build")
    parser.add_argument("--samples", type=int, default=16, help="Cycles samples for the picture")
    opts = parser.parse_args(args)
    parts = [p for p in opts.parts.split(",") if p]
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        raise ValueError(f"unknown demo parts {unknown}; known: {PARTS}")

    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    api = _runner.load_keyanim()
    output = opts.output.resolve()
    output.mkdir(parents=True, exist_ok=True)
    scene = bpy.context.scene
    demo = DemoContext(scene=scene, api=api, output=output)
    scene.frame_start, scene.frame_end = 1, demo.frame_end
    for name in parts:
        start = time.perf_counter()
        importlib.import_module(f"demo_parts.{name}").build(demo)
        print(f"demo part {name}: {time.perf_counter() - start:.2f} s")
    _frame_camera(demo)

    scene.frame_set(opts.frame if opts.frame is not None else (scene.frame_start + scene.frame_end) // 2)
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = opts.samples
    scene.cycles.use_denoising = False  # Debian's Blender 4.3 is built without OpenImageDenoise
    scene.render.resolution_x, scene.render.resolution_y = 960, 540
    scene.render.image_settings.file_format = "PNG"
    picture = output / "demo.png"
    scene.render.filepath = str(picture)
    bpy.ops.render.render(write_still=True)
    blend = output / "keyanim_demo.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    (output / "summary.txt").write_text("\n".join(demo.notes) + "\n")
    print(f"demo: wrote {blend}")
    print(f"demo: wrote {picture}")
    print(f"demo: wrote {output / 'summary.txt'}")
    return 0


if __name__ == "__main__":
    _runner.run(main)

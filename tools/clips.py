"""Short looping clips for the README (docs/img/clip_<topic>.gif), one per topic, rendered from the demo's .blend.

    .venv/bin/python tools/clips.py [--blend out/demo/keyanim_demo.blend] [--output docs/img]
    blender -b -P tools/clips.py -- [--blend ...] [--output ...]

Build the demo first (bash tools/demo.sh). Each clip shows one part of the demo scene, the other objects hidden
from the render: the eases beside linear, Blender's default timing beside constant speed, nlerp beside slerp, the
bend and the FFD animating, and the morph sequence (the compositor's frames, there and back). Frames are
rendered with Workbench (no noise, so unchanged pixels stay unchanged and cost nothing in the GIF) and written by
tools/gif.py (numpy only). A docs tool, not part of CI; look at every clip before committing it.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT / "tools"))
import _runner  # noqa: E402

SIZE = (400, 225)
STEP = 4  # every 4th frame of the demo's 120 ...
FPS = 12  # ... at 12 a second: the motion twice as fast as at 24 fps, a 2.5 s loop
CLIPS = {
    "kinegraph": {"collections": ("Demo kinegraph",), "keep": ("LINEAR", "EASE_IN", "EASE_OUT", "EASE_IN_OUT")},
    "path": {"collections": ("Demo path",), "keep": None},
    "rotation": {"collections": ("Demo rotation",), "keep": None},
    "deform": {"collections": ("Demo barr", "Demo ffd"), "keep": None},
    "dynamics": {"collections": ("Demo dynamics",), "keep": None},
}
"""clip name: the demo collections it shows and, if not all of them, the objects kept (names ending in a token)."""
MORPH_SCENE = "KeyAnim Morph"
MORPH_SIZE = 160  # px: the morph's 256x256 frames scaled down, as photographs cost far more GIF bytes than renders
MORPH_STEP, MORPH_FPS = 3, 8  # every 3rd of its 25 frames, slower than the 3D clips


def _kept(obj, keep) -> bool:
    return keep is None or any(obj.name.endswith(" " + token) for token in keep)


def _pixels(path: Path):
    """Top-down uint8 RGB pixels of a rendered PNG, read back through Blender's image loader."""
    import bpy
    import numpy as np

    image = bpy.data.images.load(str(path), check_existing=False)
    w, h = image.size
    flat = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(flat)
    bpy.data.images.remove(image)
    return np.round(flat.reshape(h, w, 4)[::-1, :, :3] * 255).astype(np.uint8)


def _render_frames(scene, frames, tmp: Path):
    import bpy
    import numpy as np

    out = []
    for frame in frames:
        scene.frame_set(frame)
        scene.render.filepath = str(tmp / f"f{frame:04d}.png")
        with bpy.context.temp_override(scene=scene):
            bpy.ops.render.render(write_still=True, scene=scene.name)
        out.append(_pixels(tmp / f"f{frame:04d}.png"))
    return np.array(out)


def _workbench(scene) -> None:
    scene.render.engine = "BLENDER_WORKBENCH"
    shading = scene.display.shading
    shading.light, shading.color_type = "STUDIO", "MATERIAL"
    shading.show_shadows, shading.show_cavity = True, False
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"


def part_clip(name: str, spec: dict, tmp: Path, hidden: set):
    """The frames of one 3D clip: its part's objects alone, the camera fitted to them (scripts/demo.py's aim);
    `hidden`: the objects the demo hides from renders (FFD cages, lattices)."""
    import bpy
    import demo as demo_script

    scene = bpy.data.scenes["Scene"]
    titles = {"Label " + c.removeprefix("Demo ") for c in spec["collections"]}  # the overview's part titles
    shown = [o for c in spec["collections"] for o in bpy.data.collections[c].all_objects
             if _kept(o, spec["keep"]) and o.name not in titles and o.name not in hidden]
    stage = {o.name for o in bpy.data.collections["Demo stage"].all_objects}
    for obj in scene.objects:
        obj.hide_render = not (obj in shown or (obj.name in stage and obj.type != "FONT"))
    corners = []  # where the part's objects go over the whole clip, not just on one frame
    for frame in range(scene.frame_start, scene.frame_end + 1, 10):
        scene.frame_set(frame)
        corners += demo_script._corners(shown)
    demo_script.aim(scene.camera, corners, aspect=SIZE[0] / SIZE[1], margin=1.08)
    _workbench(scene)
    return _render_frames(scene, range(scene.frame_start, scene.frame_end + 1, STEP), tmp / name)


def _scaled(frames, size: int):
    """Frames (F, H, W, 3) resampled bilinearly to `size` px wide (the height in proportion)."""
    import numpy as np

    f, h, w, _ = frames.shape
    height = round(size * h / w)
    y = (np.arange(height) + 0.5) * h / height - 0.5
    x = (np.arange(size) + 0.5) * w / size - 0.5
    y0, x0 = np.clip(np.floor(y).astype(int), 0, h - 2), np.clip(np.floor(x).astype(int), 0, w - 2)
    fy, fx = np.clip(y - y0, 0, 1)[:, None, None], np.clip(x - x0, 0, 1)[None, :, None]
    img = frames.astype(np.float32)
    top = img[:, y0][:, :, x0] * (1 - fx) + img[:, y0][:, :, x0 + 1] * fx
    bottom = img[:, y0 + 1][:, :, x0] * (1 - fx) + img[:, y0 + 1][:, :, x0 + 1] * fx
    return np.round(top * (1 - fy) + bottom * fy).astype(np.uint8)


def morph_clip(tmp: Path):
    """The morph scene's compositor frames, source to target and back (a loop that does not jump)."""
    import bpy
    import numpy as np

    scene = bpy.data.scenes[MORPH_SCENE]
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    frames = _scaled(_render_frames(scene, range(scene.frame_start, scene.frame_end + 1, MORPH_STEP), tmp / "morph"),
                     MORPH_SIZE)
    hold = [frames[0]] * 3 + list(frames) + [frames[-1]] * 3
    return np.array(hold + hold[-2:0:-1])


def main(args: list[str]) -> int:
    parser = _runner.parser(__file__, "Render the README's looping clips from the demo's .blend.")
    parser.add_argument("--blend", type=Path, default=ROOT / "out" / "demo" / "keyanim_demo.blend",
                        help="the demo's .blend (bash tools/demo.sh writes it)")
    parser.add_argument("--output", type=Path, default=ROOT / "docs" / "img", help="folder for clip_*.gif")
    parser.add_argument("--clips", default=",".join([*CLIPS, "morph"]), help="comma-separated clip names")
    opts = parser.parse_args(args)
    if not opts.blend.exists():
        raise ValueError(f"no demo .blend at {opts.blend}: build it first (bash tools/demo.sh)")
    import bpy
    from gif import write_gif

    _runner.load_keyanim()
    bpy.ops.wm.open_mainfile(filepath=str(opts.blend))
    hidden = {o.name for o in bpy.data.objects if o.hide_render}
    opts.output.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in opts.clips.split(","):
            (Path(tmp) / name).mkdir()
            frames = morph_clip(Path(tmp)) if name == "morph" else part_clip(name, CLIPS[name], Path(tmp), hidden)
            path = opts.output / f"clip_{name}.gif"
            size = write_gif(path, frames, MORPH_FPS if name == "morph" else FPS)
            print(f"clips: wrote {path} ({frames.shape[2]}x{frames.shape[1]}, {len(frames)} frames, "
                  f"{size // 1024} KB)", flush=True)
    return 0


if __name__ == "__main__":
    _runner.run(main)

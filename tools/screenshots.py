"""Screenshots of KeyAnim's UI for the docs (docs/img/ui_*.png): a docs tool, not part of CI or the tests, and
in tools/ rather than scripts/ because it needs Blender's GUI (`make screenshots` runs it).

Runs with Blender's GUI (not -b), the extension installed and enabled:

    blender --enable-event-simulate --python tools/screenshots.py -- --output docs/img

On a machine without a display, under a virtual X server with Mesa's software OpenGL (llvmpipe,
OpenGL 4.5), e.g. in the Debian Blender 4.3 chroot of ../shared/tools/debian-blender:

    R=/var/cache/debian-blender/trixie
    chroot $R apt-get install -y --no-install-recommends xvfb xauth x11-apps mesa-utils libgl1-mesa-dri
    mkdir -p $R/work/main && (mountpoint -q $R/work/main || mount --bind /work/main $R/work/main)
    .venv/bin/python scripts/build.py --output-dir build/dist-shot
    chroot $R /bin/bash -c 'cd /work/main && export BLENDER_USER_RESOURCES=$PWD/build/u-shot &&
        blender -b --command extension install-file -r user_default --enable build/dist-shot/keyanim-*.zip &&
        xvfb-run -a -s "-screen 0 1600x1000x24" blender --enable-event-simulate --python tools/screenshots.py -- --output docs/img'

Blender 5.2 LTS (Debian sid's package, Python 3.14, numpy 2) in the chroot of tools/debian_blender_sid.sh --gui,
which installs Xvfb, xauth, x11-apps and Mesa there; its pictures go to docs/img/blender-5.2/ (no Blender 5.0
executable was to be had: the bpy 5.0.1 wheel has no window):

    bash tools/debian_blender_sid.sh --gui
    R=/var/cache/debian-blender-sid/sid
    mkdir -p $R/work/main && (mountpoint -q $R/work/main || mount --bind /work/main $R/work/main)
    .venv/bin/python scripts/build.py --output-dir build/dist-shot52
    chroot $R /bin/bash -c 'cd /work/main && export BLENDER_USER_RESOURCES=$PWD/build/u-shot52 &&
        blender -b --command extension install-file -r user_default --enable build/dist-shot52/keyanim-*.zip &&
        xvfb-run -a -s "-screen 0 1600x1000x24" blender --enable-event-simulate --python tools/screenshots.py -- --output docs/img/blender-5.2'

(about 65 s on the shared 2-core machine).

Each shot arranges the default Layout screen (Graph Editor, Properties, compositor, 3D View),
waits for the window to draw, captures the window and writes the cropped area as an RGB PNG.
Capture: Blender's screen.screenshot; under Xvfb with llvmpipe its front-buffer read gives an
all-black picture (Blender 4.3.2, Mesa 25.0.7), so an all-black capture falls back to `xwd -root`
(package x11-apps), which reads what the X server shows. Blender quits when all shots are written.
--enable-event-simulate is needed because the sidebar tab (Region.active_panel_category, read-only in
4.3), the menu hover, the area borders, the sidebar panels and the node zoom are driven by simulated input. Positions
(MENU_ROWS, SUB_PANEL_HEADER, the crops) are for a 1600x1000 window at UI scale 1 with Blender 4.3's
factory Layout; where 5.2's differs, the constant is keyed on bpy.app.version (BLENDER_5): check every
picture after a run, on each version.
"""

from __future__ import annotations

import math
import os
import struct
import subprocess
import sys
import tempfile
import zlib
from pathlib import Path
from types import SimpleNamespace
from typing import Iterator

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts"))
import _runner  # noqa: E402

import bpy  # noqa: E402
from mathutils import Euler  # noqa: E402
import numpy as np  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "scripts" / "demo_data" / "morph"
SETTLE = 1.5  # seconds between arranging a shot and capturing it: llvmpipe needs ~0.3 s a redraw
FRAMES = (1.0, 40.0, 70.0, 120.0)
HEIGHTS = (0.0, 2.5, 0.0, 2.5)
BLENDER_5 = bpy.app.version >= (5, 0, 0)
"""Positions below differ between 4.3's factory Layout and 5.x's (measured on 5.2.2 LTS, the 5.x Blender this
machine has as an executable): each such constant names both values"""
MENU_ROWS = 384  # px from the Key menu's first item to its KeyAnim Kinegraph item (4.3 and 5.2, UI scale 1)
NODE_FILL = 0.8  # the share of the visible node editor the morph block fills at most (zoomed by wheel steps)
SUB_PANEL_HEADER = 179
"""px from the 3D View's top to the header of the first sub-panel of the KeyAnim tab (1600x1000, UI scale 1),
with a one-line report in the root panel; each further report line moves it down by REPORT_ROW"""
SUB_PANEL_X = 36  # px from the sidebar's left edge to a point on a sub-panel's header (its title)
REPORT_ROW = 20  # px of a label row at UI scale 1
PATH_KEYS = ((1, (-1.6, 0.0, 0.0)), (12, (-0.6, 0.0, 1.4)), (40, (0.9, 0.0, 1.1)), (52, (1.5, 0.0, -0.2)),
             (95, (0.2, 0.0, -1.0)), (120, (-1.2, 0.0, -0.6)))
"""The path demo's six location keys at uneven frames (scripts/demo_parts/path.py): the default timing speeds up
and slows down along them"""
ELSEWHERE = (40.0, 0.0, 0.0)  # where the objects of the path, rotation and rig shots stand, away from the others
PATH_CENTRE = (ELSEWHERE[0] - 0.05, 0.0, 0.2)  # the middle of PATH_KEYS' bounding box


def write_png(pixels: np.ndarray, path: Path) -> None:
    """Write top-down uint8 RGB pixels as a PNG (zlib level 9), without Blender's colour management."""
    height, width, _ = pixels.shape
    raw = b"".join(b"\0" + pixels[y].tobytes() for y in range(height))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 9))
                     + chunk(b"IEND", b""))


def read_xwd(path: Path) -> np.ndarray:
    """Top-down uint8 RGB pixels of a 24/32-bit TrueColor XWD dump (what `xwd -root` writes under Xvfb)."""
    data = path.read_bytes()
    header = struct.unpack(">25I", data[:100])
    size, depth, width, height, bits, line, colours = header[0], header[3], header[4], header[5], header[11], \
        header[12], header[19]
    if depth != 24 or bits != 32:
        raise ValueError(f"{path}: XWD depth {depth}, {bits} bits per pixel; need a 24-bit screen, 32 bits a pixel")
    start = size + 12 * colours
    rows = np.frombuffer(data[start:start + line * height], np.uint8).reshape(height, line)
    return np.ascontiguousarray(rows[:, :width * 4].reshape(height, width, 4)[:, :, 2::-1])


def capture_window(window: bpy.types.Window, mode: str) -> np.ndarray:
    """The window's pixels, top-down uint8 RGB: Blender's screenshot, or the X server's (xwd) if that is black."""
    with tempfile.TemporaryDirectory() as tmp:
        if mode in ("auto", "blender"):
            path = Path(tmp) / "window.png"
            with bpy.context.temp_override(window=window):
                bpy.ops.screen.screenshot(filepath=str(path))
            image = bpy.data.images.load(str(path), check_existing=False)
            w, h = image.size
            flat = np.empty(w * h * 4, np.float32)
            image.pixels.foreach_get(flat)
            bpy.data.images.remove(image)
            pixels = np.round(flat.reshape(h, w, 4)[::-1, :, :3] * 255).astype(np.uint8)
            if pixels.any() or mode == "blender":
                return pixels
        path = Path(tmp) / "root.xwd"
        subprocess.run(["xwd", "-root", "-silent", "-out", str(path)], check=True)
        pixels = read_xwd(path)
    return pixels[:window.height, :window.width]


def crop(pixels: np.ndarray, window: bpy.types.Window, x: int, y: int, width: int, height: int) -> np.ndarray:
    """The window rectangle (Blender's coordinates: x right, y up from the bottom left) out of top-down pixels."""
    top = window.height - (y + height)
    return pixels[max(top, 0):top + height, max(x, 0):x + width]


def region(area: bpy.types.Area, kind: str) -> bpy.types.Region:
    return next(r for r in area.regions if r.type == kind)


def biggest_area(screen: bpy.types.Screen) -> bpy.types.Area:
    return max(screen.areas, key=lambda a: a.width * a.height)


def show_sidebar(window: bpy.types.Window, area: bpy.types.Area, category: str = "KeyAnim") -> Iterator[float]:
    """Open the area's sidebar (N) and turn its tabs with Ctrl+Wheel until `category` shows (read-only in RNA)."""
    area.spaces.active.show_region_ui = True
    yield SETTLE
    sidebar = region(area, "UI")
    seen = []
    for _ in range(20):
        seen.append(sidebar.active_panel_category)
        if seen[-1] == category:
            return
        # over the tab strip at the sidebar's right edge, where Ctrl+Wheel cannot change a field
        window.event_simulate("WHEELDOWNMOUSE", "PRESS", x=sidebar.x + sidebar.width - 8,
                              y=sidebar.y + sidebar.height - 60, ctrl=True)
        yield 0.3
    raise RuntimeError(f"no sidebar tab {category!r} in {area.type}; saw {seen}")


def build_scene(api) -> dict:
    """A ball keyed on z with an eased kinegraph, a bent spoon, an FFD kettle, a feature morph in the compositor."""
    from demo_parts import barr  # scripts/ is on sys.path (above)

    scene = bpy.context.scene
    for obj in list(bpy.data.objects):
        if obj.type == "MESH":
            bpy.data.objects.remove(obj)
    scene.frame_start, scene.frame_end = 1, 120

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.4, location=(-3.0, 0.0, 0.0))
    ball = bpy.context.active_object
    ball.name = "Ball"
    for frame, height in zip(FRAMES, HEIGHTS):
        ball.location.z = height
        ball.keyframe_insert("location", index=2, frame=frame)
    api.apply_kinegraph("Ball", "location", "EASE_IN_OUT", index=2, shape="SINE",
                        frame_start=FRAMES[0], frame_end=FRAMES[-1])
    reports = {"kinegraph": scene.keyanim.last_report}
    settings = scene.keyanim.kinegraph
    settings.kind, settings.shape = "EASE_IN_OUT", "SINE"
    bpy.ops.keyanim.kinegraph_preview()

    spoon = bpy.data.objects.new("Spoon", barr.spoon_mesh())
    scene.collection.objects.link(spoon)
    lower, upper, theta0 = 0.35, 1.0, math.radians(75.0)
    api.add_deformer(spoon, "BEND", axis="Z", fit_bounds=False, lower=lower, upper=upper, center=lower,
                     curvature=theta0 / (upper - lower), profile=barr.SPOON_PROFILE)

    bpy.ops.mesh.primitive_cylinder_add(radius=0.8, depth=1.6, vertices=32, location=(0.0, 6.0, 0.8))
    kettle = bpy.context.active_object
    kettle.name = "Kettle"
    cage = api.add_ffd("Kettle", resolution=(3, 3, 3))
    reports["ffd"] = scene.keyanim.last_report
    verts = cage.data.vertices  # the cage is a mesh: widen its top layer, the kettle flares out
    top = max(v.co.z for v in verts)
    cx, cy = (sum(v.co.x for v in verts) / len(verts), sum(v.co.y for v in verts) / len(verts))
    for v in verts:
        if abs(v.co.z - top) < 1e-6:
            v.co.x, v.co.y = cx + 1.6 * (v.co.x - cx), cy + 1.6 * (v.co.y - cy)
    cage.data.update()

    morph = bpy.data.scenes.new("KeyAnim Morph")  # its own scene: its keyed inputs stay out of the Graph Editor
    with bpy.context.temp_override(scene=morph):  # made from a rig, so that its Live Edit panel shows the toggle
        api.add_morph_rig("FEATURE", str(DATA / "astronaut.jpg"), str(DATA / "cat.jpg"),
                          spec_path=str(DATA / "astronaut_cat.json"), name="Face Rig")
        api.add_image_morph("FEATURE", str(DATA / "astronaut.jpg"), str(DATA / "cat.jpg"), rig="Face Rig",
                            frames=25, map_directory=str(Path(tempfile.gettempdir()) / "keyanim-shot-maps"))
    reports["morph"] = scene.keyanim.last_report
    return {"ball": ball, "spoon": spoon, "kettle": kettle, "cage": cage, "morph": morph, "reports": reports,
            "rig": bpy.data.objects["Face Rig"]}


def hide_all(objects: list[bpy.types.Object]) -> None:
    """Hide the first shots' objects in the viewport (they stay in the file, the new ones stand elsewhere)."""
    for obj in objects:
        obj.hide_set(True)


def build_path() -> bpy.types.Object:
    """A ball keyed along the path demo's curvy path (default timing), its speed graph and native motion path."""
    origin = np.array(ELSEWHERE)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.2, segments=16, ring_count=8, location=tuple(origin))
    ball = bpy.context.active_object
    ball.name = "Path Ball"
    for frame, loc in PATH_KEYS:
        ball.location = tuple(origin + np.array(loc))
        ball.keyframe_insert("location", frame=frame)
    viz = ball.animation_visualization.motion_path
    viz.frame_start, viz.frame_end = PATH_KEYS[0][0], PATH_KEYS[-1][0]
    with bpy.context.temp_override(active_object=ball, selected_objects=[ball], selected_editable_objects=[ball]):
        bpy.ops.object.paths_calculate(range="MANUAL")
    bpy.ops.keyanim.path_speed_graph(object=ball.name)
    bpy.context.scene.frame_set(30)
    return ball


def build_arrow(api) -> bpy.types.Object:
    """A cone with the rotation demo's four quaternion keys, re-keyed as squad with 6+6-frame eases, its plot."""
    from demo_parts import rotation as demo_rotation

    rot = sys.modules[api.__name__.rsplit(".keyanim_addon", 1)[0] + ".keyanim_addon.core.rotation"]
    bpy.ops.mesh.primitive_cone_add(vertices=16, radius1=0.35, depth=0.9, location=(ELSEWHERE[0] + 15.0, 0.0, 0.0))
    arrow = bpy.context.active_object
    arrow.name = "Rotation Arrow"
    arrow.rotation_mode = "QUATERNION"
    for frame, q in zip(*demo_rotation.key_orientations(rot)):
        arrow.rotation_quaternion = q
        arrow.keyframe_insert("rotation_quaternion", frame=float(frame))
    bpy.ops.keyanim.rotation_interpolation(object=arrow.name, mode="SQUAD", kinegraph="EASE_IN_OUT",
                                           shape="DURATION", ease_in_frames=6.0, ease_out_frames=6.0)
    bpy.ops.keyanim.rotation_speed_plot(object=arrow.name)
    bpy.context.scene.frame_set(20)  # between the first two keys: the arrow tilted
    return arrow


def build_arm() -> bpy.types.Object:
    """A PLANAR3 DH chain facing the front view, posed by IK baked toward a target (the Rig panel's IK Target)."""
    base = np.array(ELSEWHERE) + (30.0, 0.0, 0.0)
    bpy.ops.keyanim.add_dh_chain(name="KeyAnim DH Arm", preset="PLANAR3", location=tuple(base))
    arm = bpy.data.objects["KeyAnim DH Arm"]
    arm.rotation_euler = (math.pi / 2, 0.0, 0.0)  # the chain's XY plane faces the front view
    target = bpy.data.objects.new("KeyAnim IK Target", None)
    target.empty_display_type, target.empty_display_size = "SPHERE", 0.15
    target.location = tuple(base + (1.4, 0.0, 1.2))
    bpy.context.scene.collection.objects.link(target)
    bpy.context.scene.keyanim.rig.ik_target = target
    bpy.ops.keyanim.solve_ik_to_keys(object=arm.name, target=target.name, frame_start=1, frame_end=120)
    return arm


def front_view(override: dict) -> None:
    """Front Orthographic (looking along +Y): the path and the DH chain lie in the XZ plane."""
    with bpy.context.temp_override(**override):
        bpy.ops.view3d.view_axis(type="FRONT")


def report_shift(area: bpy.types.Area, ui) -> int:
    """px the root panel's report lines beyond the first push the sub-panels down in this area's sidebar
    (`ui`: the installed extension's keyanim_addon.ui.base, which wraps the report)."""
    text = bpy.context.scene.keyanim.last_report
    context = SimpleNamespace(region=region(area, "UI"), preferences=bpy.context.preferences)
    lines = len(ui.wrap_report(text, ui.report_room(context))) if text else 1
    return (max(lines, 1) - 1) * REPORT_ROW


class Solo:
    """Shows one KeyAnim sub-panel of the 3D View's sidebar at a time: the others (and their own sub-panels) are
    unregistered while it is shown, so the shown one's header is always the first under the root panel, wherever
    new panels are added. Each panel starts in its default state (open, or closed with DEFAULT_CLOSED) the first
    time it is drawn; `open` clicks its header if a capture shows it closed."""

    def __init__(self, package: str, root: str) -> None:
        self.package = package
        ours = [c for c in bpy.types.Panel.__subclasses__() if c.__module__.startswith(package + ".")]
        self.panels = [c for c in ours if getattr(c, "bl_parent_id", "") == root]
        self.children = {p.__name__: [c for c in ours if getattr(c, "bl_parent_id", "") == p.__name__]
                         for p in self.panels}
        self.registered = {c.__name__ for c in self.panels}

    def _unregister(self, panel: type) -> None:
        if panel.__name__ in self.registered:
            for child in reversed(self.children[panel.__name__]):
                bpy.utils.unregister_class(child)
            bpy.utils.unregister_class(panel)
            self.registered.discard(panel.__name__)

    def _register(self, panel: type) -> None:
        if panel.__name__ not in self.registered:
            bpy.utils.register_class(panel)
            for child in self.children[panel.__name__]:
                bpy.utils.register_class(child)
            self.registered.add(panel.__name__)

    def show(self, name: str) -> None:
        """Only the sub-panel of class `name` (none with "")."""
        for panel in self.panels:
            if panel.__name__ != name:
                self._unregister(panel)
        for panel in self.panels:
            if panel.__name__ == name:
                self._register(panel)

    def restore(self) -> None:
        for panel in self.panels:
            self._register(panel)

    def open(self, window: bpy.types.Window, area: bpy.types.Area, name: str, mode: str,
             shift: int = 0) -> Iterator[float]:
        """Show the sub-panel `name` alone and open it (its header is SUB_PANEL_HEADER px below the area's top, plus
        `shift`) if it is closed: closed, the sidebar below its header looks as it does with no sub-panel at all."""
        sidebar = region(area, "UI")
        x, y = sidebar.x + SUB_PANEL_X, area.y + area.height - SUB_PANEL_HEADER - shift

        def below() -> np.ndarray:
            return crop(capture_window(window, mode), window, x, y - 60, 80, 30).astype(float)

        self.show("")
        yield SETTLE
        empty = below()
        self.show(name)
        yield SETTLE
        for attempt in range(2):
            if np.abs(below() - empty).mean() > 2.0:
                return
            if attempt:
                raise RuntimeError(f"screenshots: could not open {name} (its header expected at y={y})")
            window.event_simulate("MOUSEMOVE", "NOTHING", x=x, y=y)
            yield 0.3
            window.event_simulate("LEFTMOUSE", "PRESS", x=x, y=y)
            window.event_simulate("LEFTMOUSE", "RELEASE", x=x, y=y)
            yield SETTLE


def drag(window: bpy.types.Window, start: tuple[int, int], end: tuple[int, int]) -> Iterator[float]:
    """A simulated left-button drag, e.g. of the border between two areas."""
    window.event_simulate("MOUSEMOVE", "NOTHING", x=start[0], y=start[1])
    yield 0.2
    window.event_simulate("LEFTMOUSE", "PRESS", x=start[0], y=start[1])
    yield 0.2
    for k in range(1, 6):
        window.event_simulate("MOUSEMOVE", "NOTHING", x=start[0] + (end[0] - start[0]) * k // 5,
                              y=start[1] + (end[1] - start[1]) * k // 5)
        yield 0.1
    window.event_simulate("LEFTMOUSE", "RELEASE", x=end[0], y=end[1])
    yield SETTLE


def frame_right(area: bpy.types.Area, obj: bpy.types.Object, size: float, shift: float, lift: float = 0.0,
                centre=None) -> None:
    """Aim a 3D View at `obj` (or the point `centre`), `size` units wide, moved `shift` of the width right and
    `lift` of it up (the view is set directly, so the framing does not depend on view3d.view_selected run from
    a timer)."""
    from mathutils import Vector

    space = area.spaces.active
    view = space.region_3d
    view.view_distance = size * space.lens / 72.0  # 36 mm sensor and the viewport's zoom 2: `size` wide
    offset = view.view_rotation @ Vector((shift * size, lift * size, 0.0))
    view.view_location = (obj.matrix_world.translation if centre is None else Vector(centre)) - offset


def fit_nodes(window: bpy.types.Window, area: bpy.types.Area, node_region: bpy.types.Region,
              tree: bpy.types.NodeTree) -> Iterator[float]:
    """Centre the tree's nodes in the part of the node editor the sidebar leaves visible (5.x's sidebar overlaps
    it) and zoom by wheel steps until they fill NODE_FILL of it: node.view_all and a simulated Home did not change
    the zoom under Xvfb, and the block's size differs with the warp mode and the version."""
    sidebar = region(area, "UI")
    visible = node_region.width - (sidebar.width if BLENDER_5 and sidebar is not None else 0)

    def bounds() -> tuple[float, float, float, float]:
        corners = []
        for node in tree.nodes:
            x, y = node.location
            height = node.dimensions.y or 100.0
            corners += [node_region.view2d.view_to_region(x, y, clip=False),
                        node_region.view2d.view_to_region(x + node.width, y - height, clip=False)]
        xs, ys = [c[0] for c in corners], [c[1] for c in corners]
        return min(xs), min(ys), max(xs), max(ys)

    def centre() -> None:
        x0, y0, x1, y1 = bounds()
        with bpy.context.temp_override(window=window, area=area, region=node_region):
            bpy.ops.view2d.pan(deltax=int((x0 + x1) / 2 - visible / 2),
                               deltay=int((y0 + y1) / 2 - node_region.height / 2))

    x, y = node_region.x + visible // 2, node_region.y + node_region.height // 2
    window.event_simulate("MOUSEMOVE", "NOTHING", x=x, y=y)
    centre()
    yield 0.3
    for _ in range(8):
        x0, y0, x1, y1 = bounds()
        fill = max((x1 - x0) / visible, (y1 - y0) / node_region.height)
        if fill > NODE_FILL:
            event = "WHEELDOWNMOUSE"       # zoom out
        elif fill * 1.25 < NODE_FILL:
            event = "WHEELUPMOUSE"         # a wheel step zooms by about 1.25
        else:
            break
        window.event_simulate(event, "PRESS", x=x, y=y)
        yield 0.3
        centre()
        yield 0.3


def select_only(window: bpy.types.Window, obj: bpy.types.Object) -> None:
    layer = window.view_layer
    for other in layer.objects:
        other.select_set(False, view_layer=layer)
    obj.select_set(True, view_layer=layer)
    layer.objects.active = obj


def shots(window: bpy.types.Window, api, out: Path, mode: str) -> Iterator[float]:
    """Arrange, wait, capture, for each picture; yields the seconds to wait before the next step."""
    screen = window.screen
    package = api.__name__.rsplit(".keyanim_addon", 1)[0]
    ui = sys.modules[package + ".keyanim_addon.ui.base"]
    solo = Solo(package, ui.ROOT_PANELS["VIEW_3D"])
    solo.show("")  # before the 3D View's sidebar first draws: each sub-panel starts in its default state
    smooth = bpy.context.preferences.view.smooth_view
    bpy.context.preferences.view.smooth_view = 0  # views jump at once, so a shot never catches them moving
    main = biggest_area(screen)
    props = next(a for a in screen.areas if a.type == "PROPERTIES")
    with bpy.context.temp_override(window=window, screen=screen, area=main, region=region(main, "WINDOW")):
        objects = build_scene(api)
    yield SETTLE

    def save(name: str, x: int, y: int, width: int, height: int) -> None:
        pixels = crop(capture_window(window, mode), window, x, y, width, height)
        path = out / f"ui_{name}.png"
        write_png(pixels, path)
        print(f"screenshots: wrote {path} ({pixels.shape[1]}x{pixels.shape[0]}, {path.stat().st_size // 1024} KB)")

    # Graph Editor: the eased ball's z curve, the KeyAnim tab's Kinegraph panel with its preview, and the
    # kinegraph's report as if it had just been applied (each shot shows the report of its own operation)
    select_only(window, objects["ball"])
    bpy.context.scene.keyanim.last_report = objects["reports"]["kinegraph"]
    main.ui_type = "FCURVES"
    yield from show_sidebar(window, main)
    yield SETTLE
    graph = region(main, "WINDOW")
    with bpy.context.temp_override(window=window, area=main, region=graph):
        bpy.ops.graph.view_all()
        if BLENDER_5:  # 5.x's channel list starts with the action collapsed; 4.3 shows its group under it
            bpy.ops.anim.channels_expand(all=True)
        x, y = graph.view2d.view_to_region(FRAMES[1], HEIGHTS[1], clip=False)
        bpy.ops.graph.clickselect(mouse_x=x, mouse_y=y, deselect_all=True)
    yield SETTLE
    save("graph_kinegraph", main.x, main.y, main.width, main.height)

    # The Key menu, hovered onto KeyAnim's entry so that its kinds show. The menu opens with its first
    # item under the cursor; KeyAnim Kinegraph is 18 rows (MENU_ROWS px at the default UI scale) below.
    header = region(main, "HEADER")
    top = window.height - (header.y + header.height)
    cursor = (main.x + 300, header.y + header.height // 2)
    window.event_simulate("MOUSEMOVE", "NOTHING", x=cursor[0], y=cursor[1])
    yield 0.3
    with bpy.context.temp_override(window=window, area=main, region=header):
        bpy.ops.wm.call_menu(name="GRAPH_MT_key")
    yield SETTLE
    window.event_simulate("MOUSEMOVE", "NOTHING", x=cursor[0] - 60, y=cursor[1] - MENU_ROWS)
    yield SETTLE
    save("graph_key_menu", main.x, window.height - top - 580, 560, 610)
    window.event_simulate("ESC", "PRESS")
    yield 0.3
    window.event_simulate("ESC", "PRESS")
    yield SETTLE

    # Properties > Modifiers, widened and heightened: the spoon's Bend modifier and KeyAnim's profile panel.
    select_only(window, objects["spoon"])
    main.ui_type = "VIEW_3D"
    props.spaces.active.context = "MODIFIER"
    outliner = next(a for a in screen.areas if a.type == "OUTLINER")
    yield from drag(window, (props.x - 2, props.y + props.height // 2), (props.x - 160, props.y + props.height // 2))
    yield from drag(window, (props.x + props.width // 2, outliner.y - 2), (props.x + props.width // 2, outliner.y + 160))
    yield SETTLE
    bottom = 150  # crops off the timeline and the modifier's Warnings sub-panel (Blender 4.3: "Input geometry has
    # unsupported type: Mesh", from the group's curve-handle nodes; the mesh deforms correctly)
    frame_right(main, objects["spoon"], 11.0, 0.25, -0.03)
    yield SETTLE
    save("modifier_bend", props.x - 360, props.y + bottom, props.width + 360, props.height - bottom)

    # 3D View: the KeyAnim sidebar with the kettle's FFD.
    select_only(window, objects["kettle"])
    bpy.context.scene.keyanim.last_report = objects["reports"]["ffd"]
    yield from show_sidebar(window, main)
    frame_right(main, objects["kettle"], 14.0, 0.025, 0.06)
    shift = report_shift(main, ui)
    yield from solo.open(window, main, "KEYANIM_PT_ffd", mode, shift)
    save("view3d_ffd", main.x + main.width - 820, main.y + main.height - 450 - shift, 820, 450 + shift)

    # Compositor (the morph's own scene): the feature morph group and the Image Morph panel.
    home = window.scene
    window.scene = objects["morph"]
    main.ui_type = "CompositorNodeTree"
    yield from show_sidebar(window, main)
    node_region = region(main, "WINDOW")
    tree = getattr(objects["morph"], "compositing_node_group", None) or objects["morph"].node_tree  # 5.x, 4.x
    for node in tree.nodes:
        node.select = node.name.startswith("KeyAnim")
    tree.nodes.active = next(n for n in tree.nodes if n.name.startswith("KeyAnim"))
    if BLENDER_5:
        main.spaces.active.show_region_asset_shelf = False  # 5.x's node asset shelf would cover the block's foot
    overlay = getattr(main.spaces.active, "overlay", None)
    if overlay is not None and hasattr(overlay, "show_context_path"):
        overlay.show_context_path = False  # the breadcrumbs would cover the top image node's name
    yield from fit_nodes(window, main, node_region, tree)
    yield SETTLE
    save("compositor_morph", main.x, main.y, main.width, main.height)

    # 3D View again (the first scene), sidebar KeyAnim: the Path, Rotation and Rig panels, each open alone.
    window.scene = home
    main.ui_type = "VIEW_3D"
    hide_all([objects[k] for k in ("ball", "spoon", "kettle", "cage")])
    override = dict(window=window, screen=screen, area=main, region=region(main, "WINDOW"))
    with bpy.context.temp_override(**override):
        ball = build_path()
    select_only(window, ball)
    front_view(override)
    frame_right(main, ball, 8.5, -0.11, 0.1, centre=PATH_CENTRE)
    yield from solo.open(window, main, "KEYANIM_PT_path", mode, report_shift(main, ui))
    save("view3d_path", main.x, main.y, main.width, main.height)

    with bpy.context.temp_override(**override):
        arrow = build_arrow(api)
    select_only(window, arrow)
    view = main.spaces.active.region_3d
    view.view_rotation = Euler((math.radians(70.0), 0.0, math.radians(35.0))).to_quaternion()
    view.view_perspective = "PERSP"
    frame_right(main, arrow, 5.0, -0.11, 0.1)
    shift = report_shift(main, ui)
    yield from solo.open(window, main, "KEYANIM_PT_rotation", mode, shift)
    save("view3d_rotation", main.x, main.y + main.height - 840 - shift, main.width, 840 + shift)  # to the panels' end

    with bpy.context.temp_override(**override):
        arm = build_arm()
    select_only(window, arm)
    front_view(override)
    reach = tuple(np.array(arm.matrix_world.translation) + (0.75, 0.0, 0.55))  # the middle of base and target
    frame_right(main, arm, 5.0, -0.12, 0.1, centre=reach)
    shift = report_shift(main, ui)
    yield from solo.open(window, main, "KEYANIM_PT_rig", mode, shift)
    save("view3d_rig", main.x, main.y + main.height - 660 - shift, main.width, 660 + shift)

    # Live Edit (last: it splits the 3D View): the morph's rig in Edit Mode, one line end moved, and the preview
    # beside it in the Image Editor that Live Edit opens
    yield from live_edit_shot(window, main, objects, save, solo, mode)
    solo.restore()
    bpy.context.preferences.view.smooth_view = smooth


def live_edit_shot(window: bpy.types.Window, main: bpy.types.Area, objects: dict, save, solo: "Solo",
                   mode: str) -> Iterator[float]:
    """The morph scene half-way through the morph, its rig seen from the top over its textured image planes with
    the Morph Rig panel, Live Edit turned on from the 3D View (which splits it: the preview in an Image Editor
    beside it), a target line end moved as a drag step would."""
    window.scene = objects["morph"]
    objects["morph"].frame_set(13)
    rig = objects["rig"]
    select_only(window, rig)
    bounds = (main.x, main.y, main.width, main.height)
    space = main.spaces.active
    space.shading.type, space.shading.color_type = "SOLID", "TEXTURE"
    override = dict(window=window, area=main, region=region(main, "WINDOW"))
    rig.active_shape_key_index = list(rig.data.shape_keys.key_blocks).index(rig.data.shape_keys.key_blocks["Target"])
    with bpy.context.temp_override(**override):
        bpy.ops.view3d.view_axis(type="TOP")
        bpy.ops.object.mode_set(mode="EDIT")
        bpy.ops.keyanim.morph_live_edit()
    yield SETTLE
    view = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    images = next(a for a in window.screen.areas if a.type == "IMAGE_EDITOR")
    frame_right(view, rig, 2.4, -0.2, 0.0, centre=(0.5, 0.5, 0.0))
    with bpy.context.temp_override(window=window, area=images, region=region(images, "WINDOW")):
        bpy.ops.image.view_all(fit_view=True)
    import bmesh

    edit = bmesh.from_edit_mesh(rig.data)
    edit.verts.ensure_lookup_table()
    for v in edit.verts:
        v.select = v.index == 7
    edit.verts[7].co.y += 0.08  # the mouth line's right end, up 20 px: a drag step
    bmesh.update_edit_mesh(rig.data)
    yield from solo.open(window, view, "KEYANIM_PT_morph_rig_live", mode, report_shift(view, sys.modules[
        solo.package + ".keyanim_addon.ui.base"]))
    yield SETTLE
    save("view3d_live_edit", *bounds)
    with bpy.context.temp_override(window=window, area=view, region=region(view, "WINDOW")):
        bpy.ops.keyanim.morph_live_edit(stop=True)
        bpy.ops.object.mode_set(mode="OBJECT")


def main(args: list[str]) -> int:
    parser = _runner.parser(__file__, "Screenshots of KeyAnim's UI (needs Blender's GUI).")
    parser.add_argument("--output", type=Path, default=Path("docs/img"), help="folder for ui_*.png")
    parser.add_argument("--capture", choices=("auto", "blender", "xwd"), default="auto",
                        help="auto: Blender's screenshot, xwd if it is all black")
    opts = parser.parse_args(args)
    if bpy.app.background:
        raise ValueError("screenshots need Blender's GUI: run without -b (under xvfb-run on a machine without a display)")
    if not bpy.app.use_event_simulate:
        raise ValueError("start Blender with --enable-event-simulate (the sidebar tabs are switched by simulated Ctrl+Wheel)")
    api = _runner.load_keyanim()
    out = opts.output.resolve()
    out.mkdir(parents=True, exist_ok=True)
    steps: list[Iterator[float]] = []

    def tick() -> float | None:
        try:
            if not steps:
                bpy.ops.wm.read_homefile()  # closes the splash screen
                steps.append(shots(bpy.context.window_manager.windows[0], api, out, opts.capture))
            return next(steps[0])
        except StopIteration:
            bpy.ops.wm.quit_blender()
        except Exception:
            import traceback

            traceback.print_exc()
            os._exit(1)
        return None

    bpy.app.timers.register(tick, first_interval=SETTLE, persistent=True)
    return 0


if __name__ == "__main__":
    _runner.run(main)

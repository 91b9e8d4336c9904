"""Image morphs in the compositor: rendered frames (Standard view, EXR) against the core, the saved
.blend rendering without KeyAnim, rigs and their JSON, bad input, menus."""
from __future__ import annotations

import json
import os
from types import SimpleNamespace

import bpy
import numpy as np
import pytest

from .conftest import module
from .layout_stub import Layout

W, H, FRAMES = 64, 48, 5


def core():
    """The installed extension's core morph module."""
    return module("keyanim_addon.core.morph.frames")


def nodes():
    """The installed extension's compositor writer."""
    return module("keyanim_addon.blender.morph.nodes")


def pictures() -> tuple[np.ndarray, np.ndarray]:
    """Two smooth, different float RGBA pictures (linear, opaque)."""
    y, x = np.mgrid[0:H, 0:W] / 40.0
    one = np.ones_like(x)
    s = np.stack([0.5 + 0.4 * np.sin(3 * x + y), 0.5 + 0.4 * np.cos(2 * y), 0.3 + 0.2 * x, one], -1)
    t = np.stack([0.5 + 0.4 * np.cos(2 * x - y), 0.3 + 0.3 * y, 0.6 - 0.2 * x * y, one], -1)
    return s.astype(np.float32), t.astype(np.float32)


SPECS = {
    "FEATURE": {"method": "feature", "a": 1.0, "b": 2.0, "p": 0.5,
                "source_lines": [[10, 10, 40, 12], [20, 30, 50, 40], [55, 5, 58, 40]],
                "target_lines": [[14, 8, 44, 16], [18, 34, 46, 38], [52, 8, 60, 42]]},
    "MESH": {"method": "mesh"},
    "DISSOLVE": {"method": "dissolve"},
}


def mesh_spec() -> dict:
    """A 4x4 control grid with its interior points moved."""
    g = np.stack(np.meshgrid(np.linspace(0, W, 4), np.linspace(0, H, 4)), -1)
    t = g.copy()
    t[1:-1, 1:-1] += [[[3, -2], [-2, 2]], [[1, 3], [2, -3]]]
    return {"method": "mesh", "source_mesh": g.tolist(), "target_mesh": t.tolist()}


RENDER_SETTINGS = ("resolution_x", "resolution_y", "resolution_percentage", "filepath", "dither_intensity")


@pytest.fixture(autouse=True)
def _leave_scene_as_found():
    """Restore what the morph operators change (render size, frames, view, output) and switch the
    compositor off after each test, so other tests render their 3D scene as before."""
    scene = bpy.context.scene
    r = scene.render
    saved = ({k: getattr(r, k) for k in RENDER_SETTINGS}, scene.frame_start, scene.frame_end,
             scene.frame_current, scene.view_settings.view_transform, r.image_settings.file_format,
             r.image_settings.color_depth)
    yield
    scene = bpy.context.scene
    for key, value in saved[0].items():
        setattr(scene.render, key, value)
    scene.frame_start, scene.frame_end = saved[1], saved[2]
    scene.frame_set(saved[3])
    scene.view_settings.view_transform = saved[4]
    scene.render.image_settings.file_format = saved[5]
    scene.render.image_settings.color_depth = saved[6]
    if hasattr(scene, "compositing_node_group"):
        scene.compositing_node_group = None
    else:
        scene.use_nodes = False


@pytest.fixture
def morph_files(tmp_path, clean_scene):
    """Source and target EXR files and the spec JSON of each method under tmp_path."""
    s, t = pictures()
    nodes().write_exr(str(tmp_path / "source.exr"), s)
    nodes().write_exr(str(tmp_path / "target.exr"), t)
    specs = dict(SPECS, MESH=mesh_spec())
    for method, spec in specs.items():
        (tmp_path / f"{method}.json").write_text(json.dumps(spec))
    return tmp_path, s, t, specs


def add_morph(tmp_path, method: str, **extra) -> set:
    """Run keyanim.add_image_morph headless on the test files."""
    args = dict(method=method, source_image=str(tmp_path / "source.exr"),
                target_image=str(tmp_path / "target.exr"), frames=FRAMES, frame_start=1,
                map_directory=str(tmp_path / f"maps_{method}"))
    if method != "DISSOLVE":
        args["spec_path"] = str(tmp_path / f"{method}.json")
    args.update(extra)
    return bpy.ops.keyanim.add_image_morph(**args)


def render(scene: bpy.types.Scene, frame: int, path: str) -> np.ndarray:
    """Render one frame of the compositor to a 32-bit EXR and read it back (top row first)."""
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.frame_set(frame)
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path, check_existing=False)
    try:
        return nodes().image_pixels(img)
    finally:
        bpy.data.images.remove(img)


def nodes_or_maps(warp_mode: str) -> str:
    """NODES where this Blender computes the feature warp in nodes (5.0, 5.2), else BAKED (their tests then
    check the baked maps twice, rather than skip)."""
    if warp_mode == "NODES" and not module("keyanim_addon.blender.morph.field").available():
        return "BAKED"
    return warp_mode


@pytest.mark.parametrize("method,warp_mode", [("DISSOLVE", "AUTO"), ("FEATURE", "NODES"),
                                              ("FEATURE", "BAKED"), ("MESH", "BAKED")])
def test_compositor_output_equals_the_core(morph_files, method, warp_mode):
    """The node-computed field and the baked maps against the core (Baked Warps, Auto's choice: test_morph_warps)."""
    tmp_path, s, t, specs = morph_files
    warp_mode = nodes_or_maps(warp_mode)
    assert add_morph(tmp_path, method, warp_mode=warp_mode) == {"FINISHED"}
    in_nodes = warp_mode == "NODES"
    assert (tmp_path / f"maps_{method}").exists() == (method != "DISSOLVE" and not in_nodes)
    scene = bpy.context.scene
    assert scene.frame_start == 1 and scene.frame_end == FRAMES
    assert scene.view_settings.view_transform == "Standard"
    # nodes compute the field exactly; baked maps hold the core's adaptive field (the spec's tolerance)
    spec = core().parse_spec(dict(specs[method], tolerance=0.0) if in_nodes else specs[method])
    numbers, warps, dissolves = core().sequence_weights(spec, FRAMES)
    sample = module("keyanim_addon.core.morph.sample")
    for frame in (1, 2, 3, FRAMES):
        got = render(scene, frame, str(tmp_path / f"out_{method}_{frame}.exr"))
        w, d = float(warps[frame - 1]), float(dissolves[frame - 1])
        want = core().morph_frame(s, t, spec, w, d)
        err = np.abs(got - want)[..., :3].max()
        # FEATURE (nodes on 5.x, baked maps) and DISSOLVE measured <= 1.5e-7; MESH 8.3e-4 (one
        # lookup at the composed two-pass position instead of two 1D resamplings), 4.3 to 5.0
        assert err <= 1 / 255, (method, frame, err)
        (sx, sy), (tx, ty) = core().source_coords(spec, W, H, w)
        by_map = core().cross_dissolve(sample.bilinear(s, sx, sy), sample.bilinear(t, tx, ty), d)
        assert np.abs(got - by_map)[..., :3].max() < 1e-5          # measured <= 1.2e-7
        assert np.all(np.abs(got[..., 3] - 1.0) < 1e-6)


RENDER_SCRIPT = """
import bpy, sys
scene = bpy.context.scene
assert not any(m.startswith("bl_ext.") and m.endswith("keyanim") for m in sys.modules), "KeyAnim is loaded"
scene.render.image_settings.file_format = "OPEN_EXR"
scene.render.image_settings.color_depth = "32"
scene.frame_set(3)
scene.render.filepath = sys.argv[-1]
bpy.ops.render.render(write_still=True)
"""


def render_without_keyanim(blend: str, tmp_path, tmp_path_factory) -> np.ndarray:
    """Frame 3 of the saved .blend rendered in a fresh Blender process that has no KeyAnim (a Blender executable
    with factory settings, or the bpy wheel with an empty user folder), read back (top row first)."""
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "render.py"
    script.write_text(RENDER_SCRIPT)
    after_path = str(tmp_path / "after.exr")
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path_factory.mktemp("no-keyanim")))
    binary = bpy.app.binary_path
    if binary and "python" not in Path(binary).name:      # a Blender executable: factory settings
        cmd = [binary, "-b", "--factory-startup", blend, "--python-exit-code", "1", "-P", str(script),
               "--", after_path]
    else:                                                 # the bpy wheel with an empty user folder
        cmd = [sys.executable, "-c", f"import bpy; bpy.ops.wm.open_mainfile(filepath={blend!r}); "
               f"exec(open({str(script)!r}).read())", after_path]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    img = bpy.data.images.load(after_path, check_existing=False)
    after = nodes().image_pixels(img)
    bpy.data.images.remove(img)
    return after


def test_saved_blend_renders_the_same_without_keyanim(morph_files, tmp_path_factory):
    """The field in nodes (5.0, 5.2) or the baked maps (Baked Warps and Baked Frames: their own test files)."""
    tmp_path, *_ = morph_files
    assert add_morph(tmp_path, "FEATURE", warp_mode=nodes_or_maps("NODES"), dissolve_kind="EASE_IN_OUT",
                     dissolve_shape="SINE") == {"FINISHED"}
    blend = str(tmp_path / "morph.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    before = render(bpy.context.scene, 3, str(tmp_path / "before.exr"))
    assert np.array_equal(before, render_without_keyanim(blend, tmp_path, tmp_path_factory))


def test_feature_nodes_have_keyable_warp_and_lines(morph_files):
    field = module("keyanim_addon.blender.morph.field")
    tmp_path, s, t, specs = morph_files
    if not field.available():
        with pytest.raises(RuntimeError, match="cannot compute the warp in nodes"):
            add_morph(tmp_path, "FEATURE", warp_mode="NODES")
        return
    assert add_morph(tmp_path, "FEATURE", warp_mode="NODES", warp_kind="LINEAR") == {"FINISHED"}
    scene = bpy.context.scene
    tree = module("keyanim_addon.blender.compat").compositor_tree(scene)
    node = tree.nodes["KeyAnim Feature Morph"]
    assert node.node_tree.name.startswith("KeyAnim Feature Morph")
    warp_curve = module("keyanim_addon.blender.compat").find_fcurve(tree, node.inputs["Warp"].path_from_id("default_value"))
    assert [tuple(k.co) for k in warp_curve.keyframe_points] == [(1.0, 0.0), (FRAMES, 1.0)]
    # re-key the warp by hand (a user's own timing): the frame follows the core at that weight
    warp_curve.keyframe_points[1].co.y = 0.5
    spec = core().parse_spec(dict(specs["FEATURE"], tolerance=0.0))       # nodes: the exact field
    got = render(scene, FRAMES, str(tmp_path / "half.exr"))
    want = core().morph_frame(s, t, spec, 0.5, 1.0)
    assert np.abs(got - want)[..., :3].max() < 1e-5
    # move a line: the group input is the line, no re-bake
    node.inputs["Line 1 Target Q"].default_value[0] += 4.0
    moved = np.array(specs["FEATURE"]["target_lines"], float)
    moved[0, 2] += 4.0
    spec2 = core().parse_spec(dict(specs["FEATURE"], target_lines=moved.tolist(), tolerance=0.0))
    got = render(scene, FRAMES, str(tmp_path / "moved.exr"))
    assert np.abs(got - core().morph_frame(s, t, spec2, 0.5, 1.0))[..., :3].max() < 1e-5


def test_dissolve_is_keyed_with_the_kinegraph(morph_files):
    tmp_path, *_ = morph_files
    assert add_morph(tmp_path, "DISSOLVE", dissolve_kind="EASE_IN_OUT", dissolve_shape="SINE") == {"FINISHED"}
    tree = module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene)
    node = tree.nodes["KeyAnim Cross Dissolve"]
    fcurve = module("keyanim_addon.blender.compat").find_fcurve(
        tree, node.inputs["Dissolve"].path_from_id("default_value"))
    frames = np.linspace(1, FRAMES, 33)
    got = np.array([fcurve.evaluate(f) for f in frames])
    tn = (frames - 1) / (FRAMES - 1)
    assert np.abs(got - (1 - np.cos(np.pi * tn)) / 2).max() < 1e-5   # kinegraph as native keys


@pytest.mark.parametrize("spec,reason", [
    ({"method": "feature", "source_lines": [[5, 5, 5, 5]], "target_lines": [[1, 1, 9, 9]]}, "zero length"),
    ({"method": "feature", "source_lines": [[5, 5, 9, 5]], "target_lines": [[1, 1, 9, 9], [2, 2, 3, 3]]},
     "must pair up"),
    ({"method": "mesh", "source_mesh": [[[0, 0], [64, 0]], [[0, 48], [64, 48]]],
      "target_mesh": [[[0, 0], [40, 0], [64, 0]], [[0, 48], [40, 48], [64, 48]]]}, "differ in size"),
    ({"method": "mesh", "source_mesh": [[[0, 0], [30, 0], [64, 0]], [[0, 20], [40, 20], [64, 20]],
                                        [[0, 48], [30, 48], [64, 48]]],
      "target_mesh": [[[0, 0], [30, 0], [64, 0]], [[0, 20], [70, 20], [64, 20]],
                      [[0, 48], [30, 48], [64, 48]]]}, "folded"),
])
def test_bad_specs_change_nothing(morph_files, spec, reason, capsys):
    tmp_path, *_ = morph_files
    method = spec["method"].upper()
    (tmp_path / f"{method}.json").write_text(json.dumps(spec))
    groups = set(bpy.data.node_groups.keys())
    with pytest.raises(RuntimeError, match=reason):
        add_morph(tmp_path, method)
    assert set(bpy.data.node_groups.keys()) == groups
    assert not (tmp_path / f"maps_{method}").exists()


def test_missing_image_is_refused(morph_files):
    tmp_path, *_ = morph_files
    with pytest.raises(RuntimeError, match="neither an image in this file nor a file"):
        add_morph(tmp_path, "FEATURE", source_image=str(tmp_path / "nope.png"))
    (tmp_path / "broken.png").write_bytes(b"not a png")
    with pytest.raises(RuntimeError, match="cannot read|no pixels"):
        add_morph(tmp_path, "FEATURE", target_image=str(tmp_path / "broken.png"))
    assert not (tmp_path / "maps_FEATURE").exists()


@pytest.mark.parametrize("method", ["FEATURE", "MESH"])
def test_rig_imports_and_exports_the_json(morph_files, method):
    tmp_path, _, _, specs = morph_files
    result = bpy.ops.keyanim.add_morph_rig(method=method, source_image=str(tmp_path / "source.exr"),
                                           target_image=str(tmp_path / "target.exr"),
                                           spec_path=str(tmp_path / f"{method}.json"), name="Rig")
    assert result == {"FINISHED"}
    rig = bpy.data.objects["Rig"]
    assert [k.name for k in rig.data.shape_keys.key_blocks] == ["Basis", "Source", "Target"]
    out = tmp_path / "export.json"
    assert bpy.ops.keyanim.export_morph_rig(object="Rig", filepath=str(out)) == {"FINISHED"}
    back = json.loads(out.read_text())
    keys = ("source_lines", "target_lines") if method == "FEATURE" else ("source_mesh", "target_mesh")
    for key in keys:
        # shape keys store float32 in units of the image height: 48 px * 6e-8
        assert np.abs(np.array(back[key]) - np.array(specs[method][key])).max() < 1e-4
    assert back["tolerance"] == core().parse_spec(specs[method]).tolerance      # the field's setting too
    # the rig drives the morph: move a target point, the baked map follows
    rig.data.shape_keys.key_blocks["Target"].data[1].co.x += 2.0 / H
    assert bpy.ops.keyanim.add_image_morph(method=method, rig="Rig", source_image=str(tmp_path / "source.exr"),
                                           target_image=str(tmp_path / "target.exr"), frames=3,
                                           map_directory=str(tmp_path / "rigmaps")) == {"FINISHED"}
    moved = module("keyanim_addon.blender.morph.rig").spec_json(rig)
    if method == "FEATURE":                       # vertex 1 is the end point of line 0
        assert abs(moved["target_lines"][0][2] - specs[method]["target_lines"][0][2] - 2.0) < 1e-4
    else:                                         # vertex 1 is row 0, column 1
        assert abs(moved["target_mesh"][0][1][0] - specs[method]["target_mesh"][0][1][0] - 2.0) < 1e-4


def test_mesh_rig_with_changed_vertex_count_is_refused(morph_files):
    tmp_path, *_ = morph_files
    bpy.ops.keyanim.add_morph_rig(method="MESH", source_image=str(tmp_path / "source.exr"),
                                  target_image=str(tmp_path / "target.exr"), rows=3, cols=3, name="Grid")
    rig = bpy.data.objects["Grid"]
    rig.data.vertices.add(1)
    with pytest.raises(RuntimeError, match="do not add or delete grid vertices"):
        bpy.ops.keyanim.add_image_morph(method="MESH", rig="Grid", source_image=str(tmp_path / "source.exr"),
                                        target_image=str(tmp_path / "target.exr"),
                                        map_directory=str(tmp_path / "gridmaps"))
    assert not (tmp_path / "gridmaps").exists()


def test_menu_entries(keyanim):
    op = module("keyanim_addon.ui.morph")
    for menu, draw in op.MENUS:
        funcs = getattr(getattr(bpy.types, menu).draw, "_draw_funcs", [])
        assert draw in funcs, menu
    assert "KeyAnim Feature Morph" in nodes().GROUP_NAMES.values()


def test_groups_are_native_node_groups(morph_files):
    tmp_path, *_ = morph_files
    for method in ("FEATURE", "MESH", "DISSOLVE"):
        assert add_morph(tmp_path, method, warp_mode="BAKED") == {"FINISHED"}
    for name in ("KeyAnim Feature Morph", "KeyAnim Mesh Morph", "KeyAnim Cross Dissolve"):
        group = bpy.data.node_groups[name]
        assert group.bl_idname == "CompositorNodeTree"
        assert "Dissolve" in [i.name for i in group.interface.items_tree]
    # the maps are plain EXR files beside the morph, one pair per frame
    assert sorted(os.listdir(tmp_path / "maps_MESH"))[:2] == ["map_source_0001.exr", "map_source_0002.exr"]


def _script(*args: str):
    """Run scripts/morph.py as a user would in this Blender (executable -P or python)."""
    import subprocess
    import sys
    from pathlib import Path

    from .conftest import ROOT
    path = str(ROOT / "scripts" / "morph.py")
    binary = bpy.app.binary_path
    if binary and "python" not in Path(binary).name:
        cmd = [binary, "-b", "--factory-startup", "-P", path, "--", *args]
    else:
        cmd = [sys.executable, path, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)


def _png(path, pixels: np.ndarray) -> None:
    """Save float pixels (top row first) as an 8-bit PNG."""
    h, w, _ = pixels.shape
    img = bpy.data.images.new("png", w, h, alpha=True)
    img.pixels.foreach_set(np.ascontiguousarray(pixels[::-1]).ravel())
    img.filepath_raw = str(path)
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)


def _read_png(path) -> np.ndarray:
    img = bpy.data.images.load(str(path), check_existing=False)
    try:
        return nodes().image_pixels(img)
    finally:
        bpy.data.images.remove(img)


def test_command_line_writes_the_sequence(morph_files):
    tmp_path, s, t, specs = morph_files
    s8, t8 = (np.round(p * 255) / 255 for p in (s, t))
    _png(tmp_path / "s.png", s8)
    _png(tmp_path / "t.png", t8)
    out = tmp_path / "seq"
    result = _script(str(tmp_path / "s.png"), str(tmp_path / "t.png"), "--spec", str(tmp_path / "FEATURE.json"),
                     "--frames", "5", "--output", str(out))
    assert result.returncode == 0, result.stderr
    assert "5/5 frames" in result.stderr
    assert sorted(p.name for p in out.iterdir()) == [f"frame_{n:04d}.png" for n in range(1, 6)]
    assert np.abs(_read_png(out / "frame_0001.png") - s8).max() < 1e-6     # frame 1 is the source
    assert np.abs(_read_png(out / "frame_0005.png") - t8).max() < 1e-6     # frame N the target
    spec = core().parse_spec(specs["FEATURE"])
    _, w, d = core().sequence_weights(spec, 5)
    want = core().morph_frame(s8.astype(np.float32), t8.astype(np.float32), spec, float(w[2]), float(d[2]),
                              blend_space="LINEAR")                    # the default: linear light
    assert np.abs(_read_png(out / "frame_0003.png") - want).max() <= 1 / 255 + 1e-6   # 8-bit rounding
    values = tmp_path / "values"                   # --blend-space file mixes the stored values
    result = _script(str(tmp_path / "s.png"), str(tmp_path / "t.png"), "--spec", str(tmp_path / "FEATURE.json"),
                     "--frames", "5", "--output", str(values), "--frame-start", "3", "--frame-end", "3",
                     "--blend-space", "file", "--quiet")
    assert result.returncode == 0, result.stderr
    want = core().morph_frame(s8.astype(np.float32), t8.astype(np.float32), spec, float(w[2]), float(d[2]))
    assert np.abs(_read_png(values / "frame_0003.png") - want).max() <= 1 / 255 + 1e-6
    part = tmp_path / "part"
    result = _script(str(tmp_path / "s.png"), str(tmp_path / "t.png"), "--spec", str(tmp_path / "FEATURE.json"),
                     "--frames", "5", "--output", str(part), "--frame-start", "3", "--frame-end", "4",
                     "--format", "exr")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in part.iterdir()) == ["frame_0003.exr", "frame_0004.exr"]


@pytest.mark.parametrize("change,reason", [
    ({"source": "missing.png"}, "does not exist"),
    ({"spec": "broken.json"}, "not valid JSON"),
    ({"frames": "1"}, "at least 2 frames"),
    ({"range": ("4", "9")}, "must lie within 1..5"),
])
def test_command_line_bad_input_writes_nothing(morph_files, change, reason):
    tmp_path, s, t, _ = morph_files
    _png(tmp_path / "s.png", s)
    _png(tmp_path / "t.png", t)
    (tmp_path / "broken.json").write_text("{nope")
    args = [str(tmp_path / change.get("source", "s.png")), str(tmp_path / "t.png"),
            "--spec", str(tmp_path / change.get("spec", "FEATURE.json")), "--frames", change.get("frames", "5"),
            "--output", str(tmp_path / "never")]
    if "range" in change:
        args += ["--frame-start", change["range"][0], "--frame-end", change["range"][1]]
    result = _script(*args)
    assert result.returncode == 2, result.stdout + result.stderr
    assert reason in result.stderr
    assert not (tmp_path / "never").exists()


def test_python_api(morph_files, keyanim):
    tmp_path, _, _, specs = morph_files
    node = keyanim.add_image_morph("DISSOLVE", str(tmp_path / "source.exr"), str(tmp_path / "target.exr"), frames=3)
    assert node.node_tree.name == "KeyAnim Cross Dissolve"
    bpy.ops.keyanim.add_morph_rig(method="FEATURE", source_image=str(tmp_path / "source.exr"),
                                  target_image=str(tmp_path / "target.exr"),
                                  spec_path=str(tmp_path / "FEATURE.json"), name="ApiRig")
    spec = keyanim.morph_spec("ApiRig")
    assert np.abs(np.array(spec["source_lines"]) - np.array(specs["FEATURE"]["source_lines"])).max() < 1e-4
    with pytest.raises(RuntimeError, match="no object named"):
        keyanim.add_image_morph("FEATURE", str(tmp_path / "source.exr"), str(tmp_path / "target.exr"), rig="Nope")


@pytest.mark.parametrize("method,warp_mode", [("FEATURE", "AUTO"), ("FEATURE", "NODES"), ("FEATURE", "BAKED"),
                                              ("MESH", "AUTO"), ("MESH", "BAKED")])
def test_transparent_border_equals_the_core(morph_files, method, warp_mode):
    """Auto (Baked Warps), the field in nodes, the baked maps."""
    tmp_path, s, t, specs = morph_files
    warp_mode = nodes_or_maps(warp_mode)
    spec = dict(specs[method], border="transparent")
    if method == "FEATURE":                           # read 6 px to the right: the right edge clears
        spec["target_lines"] = (np.array(spec["source_lines"]) - [6, 0, 6, 0]).tolist()
    (tmp_path / f"{method}.json").write_text(json.dumps(spec))
    assert add_morph(tmp_path, method, warp_mode=warp_mode) == {"FINISHED"}
    parsed = core().parse_spec(spec)
    _, warps, dissolves = core().sequence_weights(parsed, FRAMES)
    got = render(bpy.context.scene, 3, str(tmp_path / "clear.exr"))
    want = core().morph_frame(s, t, parsed, float(warps[2]), float(dissolves[2]))
    # all four channels mixed as the core does (premultiplied), also where the warp reads outside
    bad = np.argwhere(np.abs(got - want).max(-1) > 1 / 255)
    assert bad.size == 0, (len(bad), bad[:3].tolist())
    if method == "FEATURE":                           # the source half is cleared, not edge-extended
        assert got[:, -2:, 3].max() < 0.75


@pytest.mark.parametrize("method", ["DISSOLVE", "FEATURE"])
def test_target_of_another_size_is_resampled(morph_files, method):
    tmp_path, s, _, specs = morph_files
    y, x = np.mgrid[0:96, 0:128] / 80.0                  # the target at twice the size, smooth
    big = np.stack([0.5 + 0.3 * np.cos(2 * x - y), 0.3 + 0.3 * y, 0.6 - 0.2 * x * y, np.ones_like(x)], -1)
    nodes().write_exr(str(tmp_path / "target.exr"), big.astype(np.float32))
    assert add_morph(tmp_path, method) == {"FINISHED"}
    spec = core().parse_spec(specs[method])
    S, T, message = core().match_images(s, big.astype(np.float32))
    assert "128x96 resampled to the source's 64x48" in message
    _, warps, dissolves = core().sequence_weights(spec, FRAMES)
    got = render(bpy.context.scene, FRAMES, str(tmp_path / "big.exr"))
    want = core().morph_frame(S, T, spec, float(warps[-1]), float(dissolves[-1]))
    assert got.shape == (H, W, 4)
    # Blender scales bilinearly, the core averages areas: close on a smooth picture
    assert np.abs(got - want)[1:-1, 1:-1, :3].max() < 2 / 255


def test_panel_is_registered_in_the_compositor_tab(keyanim):
    panel = bpy.types.KEYANIM_PT_morph
    assert panel.bl_space_type == "NODE_EDITOR" and panel.bl_category == "KeyAnim"
    assert module("keyanim_addon.ui.morph").active_morph_node(bpy.context) is None   # no node editor here


# ---------------------------------------------------------------- colour: 8-bit sRGB files


def colour():
    """The installed extension's sRGB transfer functions."""
    return module("keyanim_addon.core.common.colour")


def _compositor_of(scene, image) -> None:
    """The scene's compositor showing one image, render size the image's, Standard view, no dither."""
    compat = module("keyanim_addon.blender.compat")
    tree = compat.compositor_tree(scene)
    tree.nodes.clear()
    node = tree.nodes.new("CompositorNodeImage")
    node.image = image
    tree.links.new(node.outputs["Image"], compat.compositor_output_socket(tree))
    nodes().setup_render(scene, image.size[0], image.size[1], 1, 2)


def test_srgb_transfer_functions_match_blenders_colour_management(tmp_path, clean_scene):
    scene = bpy.context.scene
    ramp = np.zeros((4, 256, 4), np.float32)                 # every 8-bit value in R, G and B
    ramp[..., 0] = np.arange(256) / 255
    ramp[..., 1] = ramp[:, ::-1, 0]
    ramp[..., 2] = (np.arange(256) * 7 % 256) / 255
    ramp[..., 3] = 1.0
    _png(tmp_path / "ramp.png", ramp)
    img = bpy.data.images.load(str(tmp_path / "ramp.png"))
    assert img.colorspace_settings.name == "sRGB" and not img.is_float
    _compositor_of(scene, img)
    # decode: what the compositor reads from the 8-bit file (scene-linear, EXR output)
    got = render(scene, 1, str(tmp_path / "ramp.exr"))
    want = colour().decode_image(ramp)
    # measured 2.4e-5 (at 255/255) on 5.0.1 and 4.5, whose OCIO uses a fast power function,
    # 7.5e-7 on Debian's 4.3 (ours is within 1.9e-7 of the closed form in float64)
    assert np.abs(got - want).max() < 5e-5, np.abs(got - want).max()
    # encode: the Standard view writes the linear values back to the same bytes (8-bit PNG)
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "8"
    scene.render.filepath = str(tmp_path / "ramp_out.png")
    bpy.ops.render.render(write_still=True)
    assert np.abs(_read_png(tmp_path / "ramp_out.png") - ramp).max() < 1e-6       # exactly the bytes
    # encode a float linear ramp: Blender's bytes are round(255 * linear_to_srgb(x)) (at most one
    # level apart, at rounding ties)
    lin = np.zeros((4, 1024, 4), np.float32)
    lin[..., :3] = (np.arange(1024, dtype=np.float32) / 1023)[None, :, None] ** 2.2
    lin[..., 3] = 1.0
    nodes().write_exr(str(tmp_path / "lin.exr"), lin)
    float_img = bpy.data.images.load(str(tmp_path / "lin.exr"))
    float_img.colorspace_settings.name = "Linear Rec.709"      # scene-linear colour, not data
    _compositor_of(scene, float_img)
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = str(tmp_path / "lin_out.png")
    bpy.ops.render.render(write_still=True)
    bytes_got = np.round(_read_png(tmp_path / "lin_out.png")[..., :3] * 255)
    bytes_want = np.round(colour().linear_to_srgb(lin[..., :3]) * 255)
    off = np.abs(bytes_got - bytes_want)
    assert off.max() <= 1 and off.mean() < 0.02, (off.max(), off.mean())       # measured 0 on 4.3, 4.5, 5.0.1


def _srgb_pictures(tmp_path, alpha: bool = False):
    """pictures() as 8-bit sRGB PNG files (straight alpha) and as the core reads them (premultiplied)."""
    s, t = pictures()
    s[..., :3] = s[..., :3] ** 1.6                             # darker darks: the spaces differ more
    if alpha:
        y, x = np.mgrid[0:H, 0:W]
        t[..., 3] = 0.35 + 0.65 * x / (W - 1)
    s8, t8 = (np.round(p * 255).astype(np.float32) / 255 for p in (s, t))
    _png(tmp_path / "s.png", s8)
    _png(tmp_path / "t.png", t8)
    sample = module("keyanim_addon.core.morph.sample")
    return sample.premultiply(s8), sample.premultiply(t8)


@pytest.mark.parametrize("method,warp_mode,alpha", [("DISSOLVE", "AUTO", True), ("FEATURE", "NODES", False),
                                                    ("FEATURE", "BAKED", True), ("MESH", "BAKED", False)])
def test_8bit_srgb_frames_equal_the_core_in_linear_light(morph_files, method, warp_mode, alpha):
    """The field in nodes and the baked maps (Baked Warps: test_morph_warps)."""
    tmp_path, _, _, specs = morph_files
    warp_mode = nodes_or_maps(warp_mode)
    S, T = _srgb_pictures(tmp_path, alpha)
    assert add_morph(tmp_path, method, warp_mode=warp_mode, source_image=str(tmp_path / "s.png"),
                     target_image=str(tmp_path / "t.png")) == {"FINISHED"}
    spec = core().parse_spec(specs[method])
    _, warps, dissolves = core().sequence_weights(spec, FRAMES)
    w, d = float(warps[2]), float(dissolves[2])
    got = render(bpy.context.scene, 3, str(tmp_path / "mid.exr"))            # linear, premultiplied
    want = core().morph_frame(S, T, spec, w, d, blend_space="LINEAR")        # sRGB, premultiplied
    in_linear = np.abs(got - colour().decode_image(want, premultiplied=True)).max()
    encoded = np.abs(colour().encode_image(got, premultiplied=True) - want)[..., :3].max()
    # measured in linear light: dissolve 1.1e-5, feature 1.4e-5 (Blender's 8-bit decode) on 5.0.1
    # and 4.5, 4.2e-7 on 4.3; mesh 1.2e-3 (its one composed lookup, as with float images);
    # sRGB-encoded: dissolve and feature <= 7.9e-6 (4.3: 2.7e-6), mesh 8.9e-4
    assert in_linear <= 1 / 255 and encoded <= 1 / 255, (in_linear * 255, encoded * 255)
    # the stored values mixed as they are (the old command line) differ visibly: measured 38-40/255
    values = core().morph_frame(S, T, spec, w, d)
    assert np.abs(colour().encode_image(got, premultiplied=True) - values)[..., :3].max() > 20 / 255


def test_command_line_frames_equal_the_rendered_blend(morph_files):
    """Against the float32 compositor paths (the field in nodes, baked maps); Baked Warps' half floats:
    test_morph_warps."""
    tmp_path, _, _, specs = morph_files
    _srgb_pictures(tmp_path, alpha=True)
    assert add_morph(tmp_path, "FEATURE", warp_mode=nodes_or_maps("NODES"), source_image=str(tmp_path / "s.png"),
                     target_image=str(tmp_path / "t.png")) == {"FINISHED"}
    scene = bpy.context.scene
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "8"
    scene.render.image_settings.color_mode = "RGBA"
    out = tmp_path / "cli"
    result = _script(str(tmp_path / "s.png"), str(tmp_path / "t.png"), "--spec", str(tmp_path / "FEATURE.json"),
                     "--frames", str(FRAMES), "--output", str(out), "--quiet")
    assert result.returncode == 0, result.stderr
    for frame in (1, 3, FRAMES):
        scene.frame_set(frame)
        scene.render.filepath = str(tmp_path / f"blend_{frame}.png")
        bpy.ops.render.render(write_still=True)
        rendered = _read_png(tmp_path / f"blend_{frame}.png")
        cli = _read_png(out / f"frame_{frame:04d}.png")
        levels = np.round(np.abs(rendered - cli) * 255)
        # measured: frame 3 at most 1 level (rounding ties) in 0.07 % of the channels on 5.0.1 and
        # 4.5, 0 on 4.3; frames 1 and N 0
        assert levels.max() <= 1 and levels.mean() < 0.05, (frame, levels.max(), levels.mean())
    exr = tmp_path / "cli_exr"                       # EXR frames: linear and premultiplied, as rendered
    result = _script(str(tmp_path / "s.png"), str(tmp_path / "t.png"), "--spec", str(tmp_path / "FEATURE.json"),
                     "--frames", str(FRAMES), "--output", str(exr), "--format", "EXR", "--quiet",
                     "--frame-start", "3", "--frame-end", "3")
    assert result.returncode == 0, result.stderr
    img = bpy.data.images.load(str(exr / "frame_0003.exr"), check_existing=False)
    cli = nodes().image_pixels(img)
    bpy.data.images.remove(img)
    got = render(scene, 3, str(tmp_path / "blend_3.exr"))
    assert np.abs(got - cli).max() < 1e-4, np.abs(got - cli).max()          # measured 1.1e-5 (4.3: 4e-7)


# ---------------------------------------------------------------- re-running add_image_morph


def _key_state(fcurve) -> dict:
    """Everything about an F-curve's keys, as arrays (for bit-for-bit comparisons)."""
    data = module("keyanim_addon.blender.keys").read_keys(fcurve)
    state = {"co": data.co, "handle_left": data.handle_left, "handle_right": data.handle_right,
             "extrapolation": fcurve.extrapolation, "path": fcurve.data_path}
    state.update({k: np.asarray(v) for k, v in data.enums.items()})
    state.update(data.floats)
    return state


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a if k != "path")


def _retime(tree, node, name: str) -> None:
    """What an animator does: a kinegraph (ease in) on the input's keys, then a key moved by hand."""
    timing = module("keyanim_addon.blender.morph.timing")
    stack = module("keyanim_addon.blender.kinegraph")
    compat = module("keyanim_addon.blender.compat")
    fcurve = timing.find(tree, node, name)
    action = tree.animation_data.action
    slot = compat.fcurve_slot_identifiers(action).get(fcurve.as_pointer(), "")
    recipe = {"kind": "EASE_IN", "shape": "CUBIC", "slopes": "EXPLICIT", "slope_start": 0.0, "slope_end": 0.0,
              "tension": 0.0, "ease_in_frames": 0.0, "ease_out_frames": 0.0, "jump_at": 0.5, "tolerance": 1e-4,
              "frame_start": 1.0, "frame_end": float(FRAMES), "mute": False, "sketch": []}
    stack.apply(action, slot, fcurve, [recipe])
    fcurve.keyframe_points.insert(3, 0.8 if name == "Dissolve" else 0.1)


def _morph_node(method: str):
    tree = module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene)
    return tree, tree.nodes[f"KeyAnim {dict(FEATURE='Feature Morph', MESH='Mesh Morph', DISSOLVE='Cross Dissolve')[method]}"]


@pytest.mark.parametrize("method", ["FEATURE", "MESH", "DISSOLVE"])
def test_rerun_keeps_edited_warp_and_dissolve_keys(morph_files, method):
    timing = module("keyanim_addon.blender.morph.timing")
    tmp_path, _, _, specs = morph_files
    assert add_morph(tmp_path, method, dissolve_kind="EASE_IN_OUT", dissolve_shape="SINE") == {"FINISHED"}
    tree, node = _morph_node(method)
    names = [n for n in ("Warp", "Dissolve") if n in node.inputs]
    for name in names:
        _retime(tree, node, name)
    edited = {name: _key_state(timing.find(tree, node, name)) for name in names}
    # a re-run (after editing the rig, with another length) keeps them bit for bit
    assert add_morph(tmp_path, method, frames=FRAMES + 2) == {"FINISHED"}
    tree, node = _morph_node(method)
    for name in names:
        assert _same(_key_state(timing.find(tree, node, name)), edited[name]), name
    assert bpy.context.scene.frame_end == FRAMES + 2
    # bad input changes nothing
    (tmp_path / "bad.json").write_text(json.dumps({"method": method.lower(), "source_lines": [[5, 5, 5, 5]],
                                                   "target_lines": [[1, 1, 9, 9]]}))
    if method != "DISSOLVE":
        with pytest.raises(RuntimeError):
            add_morph(tmp_path, method, spec_path=str(tmp_path / "bad.json"), keep_timing=False)
    with pytest.raises(RuntimeError, match="neither an image"):
        add_morph(tmp_path, method, source_image=str(tmp_path / "nope.png"), keep_timing=False)
    tree, node = _morph_node(method)
    for name in names:
        assert _same(_key_state(timing.find(tree, node, name)), edited[name]), name
    # told to re-key: fresh 0 -> 1 keys, the edited ones backed up and restored bit for bit
    assert add_morph(tmp_path, method, keep_timing=False, dissolve_kind="LINEAR", warp_kind="LINEAR") == {"FINISHED"}
    for name in names:
        assert [tuple(k.co) for k in timing.find(tree, node, name).keyframe_points] == [(1.0, 0.0), (FRAMES, 1.0)]
        assert timing.has_backup(tree, node, name)
    assert _panel_buttons(tree, node)["keyanim.restore_morph_timing"] == [("node", node.name)]
    assert _node_menu_buttons(tree, node) == [("keyanim.restore_morph_timing", [("node", node.name)])]
    with pytest.raises(RuntimeError, match="no morph group node"):
        bpy.ops.keyanim.restore_morph_timing(node="Nope")
    assert bpy.ops.keyanim.restore_morph_timing(node=node.name) == {"FINISHED"}
    for name in names:
        assert _same(_key_state(timing.find(tree, node, name)), edited[name]), name
        assert not timing.has_backup(tree, node, name)
    assert "keyanim.restore_morph_timing" not in _panel_buttons(tree, node)
    assert _node_menu_buttons(tree, node) == []
    with pytest.raises(RuntimeError, match="no backed-up"):
        bpy.ops.keyanim.restore_morph_timing(node=node.name)


def _compositor_context(tree, node) -> SimpleNamespace:
    """A compositor editor's drawing context with `node` active in `tree`."""
    tree.nodes.active = node
    return SimpleNamespace(space_data=SimpleNamespace(edit_tree=tree, tree_type="CompositorNodeTree"))


def _node_menu_buttons(tree, node) -> list:
    """The KeyAnim entries of the compositor's Node and right-click menus for `node` active in
    `tree`: [(operator, [(property, value), ...]), ...], the same in both menus."""
    context = _compositor_context(tree, node)
    drawn = []
    for menu, draw in module("keyanim_addon.ui.morph").MENUS:
        if menu in ("NODE_MT_node", "NODE_MT_context_menu"):
            layout = Layout()
            draw(SimpleNamespace(layout=layout), context)
            drawn.append([(item.name, list(item.props.items())) for item in layout.of("operator")])
    assert len(drawn) == 2 and drawn[0] == drawn[1]
    return drawn[0]


def _panel_buttons(tree, node) -> dict:
    """The Image Morph panel drawn for `node` active in `tree`: {operator: [(property, value), ...]}."""
    context = _compositor_context(tree, node)
    panel = module("keyanim_addon.ui.morph").KEYANIM_PT_morph
    assert panel.poll(context)
    layout = Layout()
    panel.draw(SimpleNamespace(layout=layout), context)
    buttons: dict = {}
    for item in layout.of("operator_menu_enum", "operator"):
        buttons.setdefault(item.name, []).extend(item.props.items())
    return buttons


def test_rerun_rekeys_its_own_keys(morph_files):
    timing = module("keyanim_addon.blender.morph.timing")
    tmp_path, *_ = morph_files
    assert add_morph(tmp_path, "DISSOLVE", dissolve_kind="EASE_IN_OUT", dissolve_shape="SINE") == {"FINISHED"}
    assert add_morph(tmp_path, "DISSOLVE", frames=9, dissolve_kind="EASE_IN_OUT", dissolve_shape="SINE") == {"FINISHED"}
    tree, node = _morph_node("DISSOLVE")
    fcurve = timing.find(tree, node, "Dissolve")
    frames = np.linspace(1, 9, 33)
    got = np.array([fcurve.evaluate(f) for f in frames])
    assert np.abs(got - (1 - np.cos(np.pi * (frames - 1) / 8)) / 2).max() < 1e-5     # the new length
    assert not timing.has_backup(tree, node, "Dissolve")


def test_rerun_with_another_group_moves_the_keys_by_input_name(morph_files):
    field = module("keyanim_addon.blender.morph.field")
    timing = module("keyanim_addon.blender.morph.timing")
    if not field.available():
        pytest.skip("the feature warp is computed in nodes on 5.x only")
    tmp_path, *_ = morph_files
    assert add_morph(tmp_path, "FEATURE", warp_mode="NODES") == {"FINISHED"}
    tree, node = _morph_node("FEATURE")
    for name in ("Warp", "Dissolve"):
        _retime(tree, node, name)
    dissolve = _key_state(timing.find(tree, node, "Dissolve"))
    warp = _key_state(timing.find(tree, node, "Warp"))
    old_path = dissolve["path"]
    assert add_morph(tmp_path, "FEATURE", warp_mode="BAKED") == {"FINISHED"}
    tree, node = _morph_node("FEATURE")
    assert "Warp" not in node.inputs
    moved = timing.find(tree, node, "Dissolve")
    assert moved.data_path != old_path and _same(_key_state(moved), dissolve)
    got = render(bpy.context.scene, 3, str(tmp_path / "moved.exr"))
    assert np.isfinite(got).all()
    assert node.inputs["Dissolve"].path_from_id("default_value") == moved.data_path
    # the Warp keys went with the node-computed group: backed up and removed, not left on another input
    on_node = [fc.data_path for fc in module("keyanim_addon.blender.compat").fcurves(tree)
               if fc.data_path.startswith(f'nodes["{node.name}"]')]
    assert on_node == [moved.data_path]
    backups = tree.animation_data.action[module("keyanim_addon.blender.keys").BACKUP_PROP]
    assert any(module("keyanim_addon.blender.keys").KeyData.from_dict(backups[k]).co.shape == (3, 2)
               for k in backups.keys())                  # 0, the key at 3, 1
    # and back: the Dissolve keys follow again, Warp is keyed afresh and its old keys restore
    assert add_morph(tmp_path, "FEATURE", warp_mode="NODES") == {"FINISHED"}
    tree, node = _morph_node("FEATURE")
    assert _same(_key_state(timing.find(tree, node, "Dissolve")), dissolve)
    assert len(timing.find(tree, node, "Warp").keyframe_points) == 2
    assert bpy.ops.keyanim.restore_morph_timing(node=node.name) == {"FINISHED"}
    assert _same(_key_state(timing.find(tree, node, "Warp")), warp)
    assert _same(_key_state(timing.find(tree, node, "Dissolve")), dissolve)


def test_adaptive_field_changes_the_demo_photos_8_bit_frames_by_at_most_one_level(keyanim):
    """In linear light the adaptive field's bound (2 x 1/512) holds before the sRGB encoding, whose
    slope near black is 12.92; on real photographs the encoded 8-bit frames stay within rounding."""
    import importlib.util
    from dataclasses import replace

    from .conftest import ROOT
    spec_file = importlib.util.spec_from_file_location("morph_cli", ROOT / "scripts" / "morph.py")
    cli = importlib.util.module_from_spec(spec_file)
    spec_file.loader.exec_module(cli)
    colour = module("keyanim_addon.core.common.colour")
    data = ROOT / "scripts" / "demo_data" / "morph"
    s, _ = cli.read_image(str(data / "astronaut.jpg"), 1 << 27, "LINEAR", colour)
    t, _ = cli.read_image(str(data / "cat.jpg"), 1 << 27, "LINEAR", colour)
    spec = core().parse_spec(json.loads((data / "astronaut_cat.json").read_text()))
    exact = replace(spec, tolerance=0.0)
    levels = []
    for w in (0.25, 0.5, 0.75):
        got, want = (np.round(colour.encode_image(core().morph_frame(s, t, sp, w, w), premultiplied=True) * 255)
                     for sp in (spec, exact))
        levels.append(np.abs(got - want))
    levels = np.stack(levels)
    assert levels.max() <= 1 and (levels > 0).mean() < 1e-3       # measured 1 level in 0.007 %
    assert levels.max() > 0                                          # the adaptive field did differ

"""Baked Frames (issue 23): the core morphs every frame into a half-float EXR sequence and the compositor only
reads it; rendered frames against the core, 8-bit sRGB images, the saved .blend without KeyAnim, re-runs."""
from __future__ import annotations

import os

import bpy
import numpy as np
import pytest

from .conftest import module
from .test_morph import (FRAMES, _leave_scene_as_found, _srgb_pictures, add_morph, colour,  # noqa: F401
                         core, morph_files, nodes, render, render_without_keyanim)

HALF = 2.0 ** -11
"""Half-float rounding: relative error at most 2^-11 (values here lie in [0, 1])."""


@pytest.fixture(autouse=True)
def _empty_compositor(clean_scene):
    """4.x keeps the scene's compositor tree between tests: an earlier file's morph nodes would be in it."""
    tree = module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene, create=False)
    if tree is not None:
        tree.nodes.clear()


def _frames_node(scene):
    """The Image nodes reading a baked frame sequence, and the compositor tree."""
    tree = module("keyanim_addon.blender.compat").compositor_tree(scene, create=False)
    return [n for n in tree.nodes if n.bl_idname == "CompositorNodeImage" and n.image is not None
            and os.path.basename(n.image.filepath).startswith("frame_")], tree


@pytest.mark.parametrize("method", ["FEATURE", "MESH"])
def test_rendered_frames_equal_the_core(morph_files, method):
    tmp_path, s, t, specs = morph_files
    assert add_morph(tmp_path, method, warp_mode="FRAMES") == {"FINISHED"}
    folder = tmp_path / f"maps_{method}"
    assert sorted(os.listdir(folder)) == [f"frame_{n:04d}.exr" for n in range(1, FRAMES + 1)]
    scene = bpy.context.scene
    found, tree = _frames_node(scene)
    assert len(found) == 1 and tree.nodes.active == found[0] and found[0].name == f"KeyAnim {method.title()} Morph"
    assert not any(n.bl_idname == "CompositorNodeGroup" for n in tree.nodes)
    spec = core().parse_spec(specs[method])
    _, warps, dissolves = core().sequence_weights(spec, FRAMES)
    for frame in (1, 3, FRAMES):
        got = render(scene, frame, str(tmp_path / f"frames_{method}_{frame}.exr"))
        want = core().morph_frame(s, t, spec, float(warps[frame - 1]), float(dissolves[frame - 1]))
        err = np.abs(got - want).max()
        # the core's own frame, rounded to half floats: measured 2.4e-4 (feature) and 2.4e-4 (mesh) on 5.0.1
        assert err <= HALF, (method, frame, err)
    # the render is not the baked maps' compositor frame of the mesh morph (one composed lookup): the core's
    other = core().cross_dissolve(*core().warp_pair(s, t, spec, float(warps[2])), float(dissolves[2]))
    assert np.abs(render(scene, 3, str(tmp_path / "again.exr")) - other).max() <= HALF


@pytest.mark.parametrize("method", ["FEATURE", "MESH"])
def test_8bit_srgb_frames_equal_the_core_in_linear_light(morph_files, method):
    tmp_path, _, _, specs = morph_files
    S, T = _srgb_pictures(tmp_path, alpha=True)
    assert add_morph(tmp_path, method, warp_mode="FRAMES", source_image=str(tmp_path / "s.png"),
                     target_image=str(tmp_path / "t.png")) == {"FINISHED"}
    spec = core().parse_spec(specs[method])
    _, warps, dissolves = core().sequence_weights(spec, FRAMES)
    got = render(bpy.context.scene, 3, str(tmp_path / "mid.exr"))            # linear, premultiplied
    want = core().morph_frame(S, T, spec, float(warps[2]), float(dissolves[2]), blend_space="LINEAR")
    in_linear = np.abs(got - colour().decode_image(want, premultiplied=True)).max()
    # half floats, and the core's LUT decode against its exact encode: measured 2.4e-4 on 5.0.1
    assert in_linear <= HALF + 1e-5, in_linear


def test_saved_blend_renders_the_same_without_keyanim(morph_files, tmp_path_factory):
    tmp_path, *_ = morph_files
    assert add_morph(tmp_path, "FEATURE", warp_mode="FRAMES", dissolve_kind="EASE_IN_OUT") == {"FINISHED"}
    blend = str(tmp_path / "frames.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    before = render(bpy.context.scene, 3, str(tmp_path / "before.exr"))
    assert np.array_equal(before, render_without_keyanim(blend, tmp_path, tmp_path_factory))


def test_frames_replace_a_maps_morph_and_back(morph_files):
    tmp_path, s, t, specs = morph_files
    assert add_morph(tmp_path, "MESH", warp_mode="BAKED") == {"FINISHED"}
    scene = bpy.context.scene
    assert add_morph(tmp_path, "MESH", warp_mode="FRAMES") == {"FINISHED"}
    found, tree = _frames_node(scene)
    assert len(found) == 1 and not any(n.name.startswith("KeyAnim Mesh Morph") and n not in found
                                       for n in tree.nodes)
    # KeyAnim's own Warp and Dissolve keys of the replaced group node went with it
    curves = module("keyanim_addon.blender.compat").fcurves(tree)
    assert not [fc.data_path for fc in (curves or []) if "KeyAnim Mesh Morph" in fc.data_path]
    assert add_morph(tmp_path, "MESH", warp_mode="BAKED") == {"FINISHED"}
    found, tree = _frames_node(scene)
    assert not found and tree.nodes["KeyAnim Mesh Morph"].bl_idname == "CompositorNodeGroup"
    spec = core().parse_spec(specs["MESH"])
    _, warps, dissolves = core().sequence_weights(spec, FRAMES)
    got = render(scene, 3, str(tmp_path / "maps.exr"))
    assert np.abs(got - core().morph_frame(s, t, spec, float(warps[2]), float(dissolves[2])))[..., :3].max() <= 1 / 255


def test_mesh_warp_in_nodes_is_refused_and_changes_nothing(morph_files):
    tmp_path, *_ = morph_files
    guard = module("keyanim_addon.blender.guard")
    before = guard.fingerprint()
    with pytest.raises(RuntimeError, match="cannot be computed in nodes"):
        add_morph(tmp_path, "MESH", warp_mode="NODES")
    assert guard.fingerprint() == before


def test_exr_writer_round_trips_through_blender(tmp_path, clean_scene):
    exr = module("keyanim_addon.blender.morph.exr")
    rng = np.random.default_rng(4)
    pixels = (rng.random((9, 7, 4)) * 3 - 1).astype(np.float32)
    size = exr.write_half_rgba(str(tmp_path / "x.exr"), pixels)
    assert size == os.path.getsize(tmp_path / "x.exr")
    img = bpy.data.images.load(str(tmp_path / "x.exr"), check_existing=False)
    try:
        assert tuple(img.size) == (7, 9) and img.is_float
        got = nodes().image_pixels(img)
    finally:
        bpy.data.images.remove(img)
    assert np.array_equal(got, pixels.astype(np.float16).astype(np.float32))
    with pytest.raises(ValueError, match="needs \\(H, W, 4\\)"):
        exr.write_half_rgba(str(tmp_path / "bad.exr"), pixels[..., :3])


def test_dialog_offers_baked_frames_for_both_warps(morph_files):
    from .test_morph_nodes import _dialog
    for method in ("FEATURE", "MESH"):
        drawn = _dialog(method=method, warp_mode="FRAMES").names("prop")
        assert {"warp_mode", "map_directory"} <= set(drawn), method
    items = bpy.ops.keyanim.add_image_morph.get_rna_type().properties["warp_mode"].enum_items
    assert "FRAMES" in items.keys()


def test_api_returns_the_frames_node(morph_files, keyanim):
    tmp_path, *_ = morph_files
    node = keyanim.add_image_morph(method="FEATURE", source_image=str(tmp_path / "source.exr"),
                                   target_image=str(tmp_path / "target.exr"), spec_path=str(tmp_path / "FEATURE.json"),
                                   frames=FRAMES, warp_mode="FRAMES", map_directory=str(tmp_path / "api"))
    assert node.bl_idname == "CompositorNodeImage" and node.image.source == "SEQUENCE"
    assert node.frame_duration == FRAMES and len(os.listdir(tmp_path / "api")) == FRAMES


def test_supersampled_frames_equal_the_core(morph_files):
    import json
    tmp_path, s, t, specs = morph_files
    data = dict(specs["FEATURE"], supersample=2)
    (tmp_path / "super.json").write_text(json.dumps(data))
    assert add_morph(tmp_path, "FEATURE", warp_mode="FRAMES", spec_path=str(tmp_path / "super.json")) == {"FINISHED"}
    spec = core().parse_spec(data)
    assert spec.supersample == 2
    _, warps, dissolves = core().sequence_weights(spec, FRAMES)
    got = render(bpy.context.scene, 3, str(tmp_path / "super.exr"))
    want = core().morph_frame(s, t, spec, float(warps[2]), float(dissolves[2]))
    once = core().morph_frame(s, t, core().parse_spec(specs["FEATURE"]), float(warps[2]), float(dissolves[2]))
    assert np.abs(got - want).max() <= HALF
    # supersampling is applied, not ignored: the smooth pictures change little (measured 2.0e-3), but more than
    # half-float rounding
    assert np.abs(got - once).max() > 2 * HALF

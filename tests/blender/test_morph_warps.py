"""Baked Warps (issue 23, Auto's choice for feature and mesh morphs): the core bakes both images warped to every
frame's shape into one multilayer half-float EXR per frame, the compositor mixes them by the keyable Dissolve.
Rendered frames against the core, a keyed Dissolve, 8-bit sRGB images, the saved .blend without KeyAnim, re-runs
that replace the files, failures that leave nothing."""
from __future__ import annotations

import json
import os

import bpy
import numpy as np
import pytest

from .conftest import module
from .test_morph import (FRAMES, _leave_scene_as_found, _srgb_pictures, add_morph, colour,  # noqa: F401
                         core, morph_files, render, render_without_keyanim)

HALF = 2.0 ** -11
"""Half-float rounding: relative error at most 2^-11 (values here lie in [0, 1]); the mix of two rounded images
(weights 1 - d and d) stays within it."""


def warps():
    return module("keyanim_addon.blender.morph.warps")


@pytest.fixture(autouse=True)
def _empty_compositor(clean_scene):
    """4.x keeps the scene's compositor tree between tests: an earlier file's morph nodes would be in it."""
    tree = module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene, create=False)
    if tree is not None:
        tree.nodes.clear()


def _tree():
    return module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene)


def _files(folder) -> list[str]:
    return sorted(os.listdir(folder)) if os.path.isdir(folder) else []


@pytest.mark.parametrize("method", ["FEATURE", "MESH"])
def test_auto_bakes_warps_whose_render_equals_the_core(morph_files, method):
    tmp_path, s, t, specs = morph_files
    assert add_morph(tmp_path, method) == {"FINISHED"}            # warp_mode AUTO
    folder = tmp_path / f"maps_{method}"
    assert _files(folder) == [f"warps_{n:04d}.exr" for n in range(1, FRAMES + 1)]
    tree = _tree()
    node = tree.nodes[f"KeyAnim {method.title()} Morph"]
    assert warps().is_warps(node) and tree.nodes.active == node
    assert node.node_tree.get(warps().GROUP_PROPERTY) == "OPAQUE"        # opaque pictures: one Mix node
    assert [i.name for i in node.inputs] == ["Source", "Target", "Dissolve"]
    images = [n for n in tree.nodes if n.bl_idname == "CompositorNodeImage"]
    assert len(images) == 1 and images[0].image.type == "MULTILAYER"       # one file read per frame
    assert {link.from_socket.name for link in tree.links if link.to_node == node} == {"Source", "Target"}
    assert "baked 5 frames" in bpy.context.scene.keyanim.last_report
    spec = core().parse_spec(specs[method])
    _, ws, ds = core().sequence_weights(spec, FRAMES)
    for frame in (1, 3, FRAMES):
        got = render(bpy.context.scene, frame, str(tmp_path / f"w_{method}_{frame}.exr"))
        want = core().morph_frame(s, t, spec, float(ws[frame - 1]), float(ds[frame - 1]))
        err = np.abs(got - want).max()
        # the core's frame, its two warped images rounded to half floats: measured 2.4e-4 on 5.0.1 and 4.3
        assert err <= HALF, (method, frame, err)


@pytest.mark.parametrize("method", ["FEATURE", "MESH"])
def test_a_keyed_dissolve_changes_the_render_as_the_core_says(morph_files, method):
    tmp_path, s, t, specs = morph_files
    assert add_morph(tmp_path, method, dissolve_kind="EASE_IN_OUT", dissolve_shape="SINE") == {"FINISHED"}
    tree = _tree()
    node = tree.nodes[f"KeyAnim {method.title()} Morph"]
    fcurve = module("keyanim_addon.blender.morph.timing").find(tree, node, "Dissolve")
    frames = np.linspace(1, FRAMES, 17)
    tn = (frames - 1) / (FRAMES - 1)
    assert np.abs([fcurve.evaluate(f) for f in frames] - (1 - np.cos(np.pi * tn)) / 2).max() < 1e-5
    # the user re-keys the dissolve: the last frame half-way, the warp at its end (baked)
    fcurve.keyframe_points[-1].co.y = 0.5
    fcurve.update()
    spec = core().parse_spec(specs[method])
    got = render(bpy.context.scene, FRAMES, str(tmp_path / "half.exr"))
    d = float(fcurve.evaluate(FRAMES))
    assert d == pytest.approx(0.5, abs=1e-6)
    want = core().morph_frame(s, t, spec, 1.0, d)
    assert np.abs(got - want).max() <= HALF                  # measured 2.4e-4 on 5.0.1 and 4.3
    # and it differs from the unkeyed frame (the target) visibly
    assert np.abs(got - core().morph_frame(s, t, spec, 1.0, 1.0)).max() > 0.05


def test_8bit_srgb_warps_equal_the_core_in_linear_light(morph_files):
    tmp_path, _, _, specs = morph_files
    S, T = _srgb_pictures(tmp_path, alpha=True)
    assert add_morph(tmp_path, "FEATURE", source_image=str(tmp_path / "s.png"),
                     target_image=str(tmp_path / "t.png")) == {"FINISHED"}
    spec = core().parse_spec(specs["FEATURE"])
    _, ws, ds = core().sequence_weights(spec, FRAMES)
    got = render(bpy.context.scene, 3, str(tmp_path / "mid.exr"))            # linear, premultiplied
    want = core().morph_frame(S, T, spec, float(ws[2]), float(ds[2]), blend_space="LINEAR")
    in_linear = np.abs(got - colour().decode_image(want, premultiplied=True)).max()
    # half floats, and the core's LUT decode against its exact encode: measured 1.8e-4 on 5.0.1 and 4.3
    assert in_linear <= HALF + 1e-5, in_linear


def test_transparent_border_and_supersampling_reach_the_warps(morph_files):
    tmp_path, s, t, specs = morph_files
    data = dict(specs["FEATURE"], border="transparent", supersample=2)
    data["target_lines"] = (np.array(data["source_lines"]) - [6, 0, 6, 0]).tolist()
    (tmp_path / "clear.json").write_text(json.dumps(data))
    assert add_morph(tmp_path, "FEATURE", spec_path=str(tmp_path / "clear.json")) == {"FINISHED"}
    assert "supersample" not in bpy.context.scene.keyanim.last_report     # no warning: it applies here
    node = _tree().nodes["KeyAnim Feature Morph"]
    assert node.node_tree.get(warps().GROUP_PROPERTY) == "ALPHA"         # transparent borders: alpha mixed apart
    spec = core().parse_spec(data)
    _, ws, ds = core().sequence_weights(spec, FRAMES)
    got = render(bpy.context.scene, 3, str(tmp_path / "clear.exr"))
    want = core().morph_frame(s, t, spec, float(ws[2]), float(ds[2]))
    assert np.abs(got - want).max() <= HALF                  # all four channels, premultiplied: measured 2.4e-4
    assert got[:, -2:, 3].max() < 0.75                       # the source half is cleared, not edge-extended


def test_saved_blend_renders_the_same_without_keyanim(morph_files, tmp_path_factory):
    tmp_path, *_ = morph_files
    assert add_morph(tmp_path, "MESH", dissolve_kind="EASE_IN_OUT") == {"FINISHED"}
    blend = str(tmp_path / "warps.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    before = render(bpy.context.scene, 3, str(tmp_path / "before.exr"))
    assert np.array_equal(before, render_without_keyanim(blend, tmp_path, tmp_path_factory))


def _orphans() -> list[str]:
    return [i.name for i in bpy.data.images if i.users == 0 and i.source == "SEQUENCE"]


def test_a_rerun_replaces_the_files_and_leaves_nothing_behind(morph_files):
    tmp_path, s, t, specs = morph_files
    folder = tmp_path / "maps_FEATURE"
    assert add_morph(tmp_path, "FEATURE", frames=FRAMES + 2) == {"FINISHED"}
    assert len(_files(folder)) == FRAMES + 2
    groups = len(bpy.data.node_groups)
    # another rig and a shorter morph: the files are the new bake's, none of the longer one's stays
    moved = dict(specs["FEATURE"], target_lines=(np.array(specs["FEATURE"]["target_lines"]) + [3, 0, 3, 0]).tolist())
    (tmp_path / "FEATURE.json").write_text(json.dumps(moved))
    assert add_morph(tmp_path, "FEATURE") == {"FINISHED"}
    assert _files(folder) == [f"warps_{n:04d}.exr" for n in range(1, FRAMES + 1)]
    assert _orphans() == [] and len(bpy.data.node_groups) == groups
    assert len([n for n in _tree().nodes if n.bl_idname == "CompositorNodeImage"]) == 1
    spec = core().parse_spec(moved)
    _, ws, ds = core().sequence_weights(spec, FRAMES)
    got = render(bpy.context.scene, 3, str(tmp_path / "moved.exr"))
    assert np.abs(got - core().morph_frame(s, t, spec, float(ws[2]), float(ds[2]))).max() <= HALF
    # a switch to the baked maps and to Baked Frames leaves only that mode's files and no unused image
    assert add_morph(tmp_path, "FEATURE", warp_mode="BAKED") == {"FINISHED"}
    assert {f.rsplit("_", 1)[0] for f in _files(folder)} == {"map_source", "map_target"}
    assert _orphans() == []
    assert add_morph(tmp_path, "FEATURE", warp_mode="FRAMES") == {"FINISHED"}
    assert _files(folder) == [f"frame_{n:04d}.exr" for n in range(1, FRAMES + 1)] and _orphans() == []
    assert add_morph(tmp_path, "FEATURE", warp_mode="WARPS") == {"FINISHED"}
    assert _files(folder) == [f"warps_{n:04d}.exr" for n in range(1, FRAMES + 1)] and _orphans() == []


def test_a_failed_bake_leaves_the_file_and_the_folder_as_they_were(morph_files, monkeypatch):
    tmp_path, *_ = morph_files
    guard = module("keyanim_addon.blender.guard")
    # a folder that cannot be made (a file is in the way): nothing written, nothing added
    (tmp_path / "blocker").write_text("x")
    before = guard.fingerprint()
    with pytest.raises(RuntimeError, match="cannot write the warped images"):
        add_morph(tmp_path, "MESH", map_directory=str(tmp_path / "blocker" / "sub"))
    assert guard.fingerprint() == before
    # a disk that fills up on the third frame of a re-bake: the earlier bake's files stay byte for byte
    assert add_morph(tmp_path, "MESH") == {"FINISHED"}
    folder = tmp_path / "maps_MESH"
    kept = {name: (folder / name).read_bytes() for name in _files(folder)}
    before = guard.fingerprint()
    write, calls = warps().write_pair, []

    def full_disk(path, pair):
        calls.append(path)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return write(path, pair)
    monkeypatch.setattr(warps(), "write_pair", full_disk)
    with pytest.raises(RuntimeError, match="No space left"):
        add_morph(tmp_path, "MESH", frames=FRAMES + 1, keep_timing=False)
    assert len(calls) == 3
    assert {name: (folder / name).read_bytes() for name in _files(folder)} == kept
    assert guard.fingerprint() == before
    assert not (folder / module("keyanim_addon.blender.morph.staging").STAGING).exists()


def test_the_dialog_offers_baked_warps_and_auto_says_so(morph_files):
    from .test_morph_nodes import _dialog
    items = bpy.ops.keyanim.add_image_morph.get_rna_type().properties["warp_mode"].enum_items
    assert items.keys()[:2] == ["AUTO", "WARPS"]
    assert "Baked Warps" in items["AUTO"].description and "Dissolve" in items["WARPS"].description
    assert "Warp" in items["NODES"].description and "line" in items["NODES"].description
    for method in ("FEATURE", "MESH"):
        for mode in ("AUTO", "WARPS"):
            assert {"warp_mode", "map_directory"} <= set(_dialog(method=method, warp_mode=mode).names("prop"))


def test_multilayer_writer_round_trips_through_blender(tmp_path, clean_scene):
    """Each pass of the one file reaches the compositor as its own output, value for value (half floats)."""
    exr = module("keyanim_addon.blender.morph.exr")
    compat = module("keyanim_addon.blender.compat")
    rng = np.random.default_rng(5)
    a, b = (rng.random((9, 7, 4)).astype(np.float32) for _ in range(2))
    size = exr.write_half_layers(str(tmp_path / "two.exr"), {"Source": a, "Target": b}, "Warp")
    assert size == os.path.getsize(tmp_path / "two.exr")
    scene = bpy.context.scene
    tree = compat.compositor_tree(scene)
    tree.nodes.clear()
    node = tree.nodes.new("CompositorNodeImage")
    node.image = warps().warps_image(str(tmp_path / "two.exr"))
    node.image.source = "FILE"
    module("keyanim_addon.blender.morph.nodes").setup_render(scene, 7, 9, 1, 2)
    for name, want in (("Source", a), ("Target", b)):
        tree.links.new(compat.socket(node, name, out=True), compat.compositor_output_socket(tree))
        got = render(scene, 1, str(tmp_path / f"{name}.exr"))
        assert np.array_equal(got, want.astype(np.float16).astype(np.float32)), name
    with pytest.raises(ValueError, match="one shape"):
        exr.write_half_layers(str(tmp_path / "bad.exr"), {"Source": a, "Target": b[:, :3]}, "Warp")

"""Baked Frames and Baked Maps write all or nothing, as Baked Warps does (test_morph_warps): a re-bake whose disk
fills up part-way leaves the earlier bake's files byte for byte, no staging folder, and the file as it was; a first
bake that fails leaves no morph folder. And a bake leaves no whole-frame arrays of the core kept in Blender."""
from __future__ import annotations

import os

import bpy
import pytest

from .conftest import module
from .test_morph import FRAMES, add_morph, morph_files  # noqa: F401

WRITERS = {"FRAMES": ("keyanim_addon.blender.morph.exr", "write_half_rgba"),
           "BAKED": ("keyanim_addon.blender.morph.nodes", "write_exr")}
"""Per warp mode, the module and function that write one of its files."""


@pytest.fixture(autouse=True)
def _empty_compositor(clean_scene):
    """4.x keeps the scene's compositor tree between tests: an earlier file's morph nodes would be in it."""
    tree = module("keyanim_addon.blender.compat").compositor_tree(bpy.context.scene, create=False)
    if tree is not None:
        tree.nodes.clear()


def _files(folder) -> list[str]:
    return sorted(os.listdir(folder)) if os.path.isdir(folder) else []


def _full_disk_on(monkeypatch, mode: str, call: int) -> list:
    """Make the mode's writer fail with ENOSPC on its `call`-th file; the paths it was asked to write."""
    owner, name = WRITERS[mode]
    writer_module = module(owner)
    write, calls = getattr(writer_module, name), []

    def full_disk(path, *args):
        calls.append(path)
        if len(calls) == call:
            raise OSError(28, "No space left on device")
        return write(path, *args)
    monkeypatch.setattr(writer_module, name, full_disk)
    return calls


@pytest.mark.parametrize("mode", ["FRAMES", "BAKED"])
def test_a_rebake_that_fails_leaves_the_earlier_files_and_the_file(morph_files, monkeypatch, mode):
    tmp_path, *_ = morph_files
    guard = module("keyanim_addon.blender.guard")
    assert add_morph(tmp_path, "MESH", warp_mode=mode) == {"FINISHED"}
    folder = tmp_path / "maps_MESH"
    kept = {name: (folder / name).read_bytes() for name in _files(folder)}
    assert len(kept) == FRAMES * (2 if mode == "BAKED" else 1)
    before = guard.fingerprint()
    calls = _full_disk_on(monkeypatch, mode, 3)
    with pytest.raises(RuntimeError, match="No space left"):
        add_morph(tmp_path, "MESH", warp_mode=mode, frames=FRAMES + 1, keep_timing=False)
    assert len(calls) == 3
    # the failed bake wrote into the staging folder only, which is gone
    assert all(os.path.basename(os.path.dirname(p)) == module("keyanim_addon.blender.morph.staging").STAGING
               for p in calls)
    assert {name: (folder / name).read_bytes() for name in _files(folder)} == kept
    assert guard.fingerprint() == before


@pytest.mark.parametrize("mode", ["FRAMES", "BAKED"])
def test_a_first_bake_that_fails_leaves_no_folder(morph_files, monkeypatch, mode):
    tmp_path, *_ = morph_files
    guard = module("keyanim_addon.blender.guard")
    before = guard.fingerprint()
    _full_disk_on(monkeypatch, mode, 2)
    with pytest.raises(RuntimeError, match="No space left"):
        add_morph(tmp_path, "FEATURE", warp_mode=mode)
    assert not (tmp_path / "maps_FEATURE").exists()
    assert guard.fingerprint() == before


def test_a_staging_folder_left_by_a_killed_blender_is_not_baked_in(morph_files):
    tmp_path, *_ = morph_files
    folder = tmp_path / "maps_FEATURE"
    stale = folder / module("keyanim_addon.blender.morph.staging").STAGING
    stale.mkdir(parents=True)
    (stale / "stale.exr").write_bytes(b"not this bake's")
    assert add_morph(tmp_path, "FEATURE", warp_mode="FRAMES") == {"FINISHED"}
    assert _files(folder) == [f"frame_{n:04d}.exr" for n in range(1, FRAMES + 1)]


@pytest.mark.parametrize("mode", ["WARPS", "FRAMES"])
def test_a_bake_leaves_no_kept_frame_arrays(morph_files, mode):
    """The core keeps a mesh frame's pass-1 image between frames (sample.FRAME_ARRAYS, for Live Edit's drags);
    a bake drops it when it ends, also when it fails."""
    tmp_path, *_ = morph_files
    kept = module("keyanim_addon.core.morph.sample").FRAME_ARRAYS
    assert add_morph(tmp_path, "MESH", warp_mode=mode) == {"FINISHED"}
    assert kept.kept_bytes() == 0

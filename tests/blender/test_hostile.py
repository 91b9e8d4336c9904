"""Hostile input and production files (issue 21): linked and overridden data, non-finite and huge values,
shared actions, locked or modified F-curves, half-applied work. Each case is refused with a message naming what was
wrong, and the file is left exactly as it was (guard.fingerprint before == after), or handled and said so."""

from __future__ import annotations

import math

import bpy
import numpy as np
import pytest

from .conftest import module, share_action

LOC_KEYS = [(1, (0.0, 0.0, 0.0)), (10, (3.0, 1.0, 0.5)), (20, (5.0, 4.0, 1.0)), (30, (2.0, 6.0, 2.0))]


def _guard():
    return module("keyanim_addon.blender.guard")


def _fingerprint():
    """The guard's fingerprint of every datablock, taken after evaluating the current frame (so that animation
    already in the file has been applied to the objects' transforms)."""
    scene = bpy.context.scene
    scene.frame_set(scene.frame_current)
    return _guard().fingerprint()


def keyed_object(name: str = "Ball", mesh: bool = True, keys=LOC_KEYS, rotation: bool = True) -> bpy.types.Object:
    """A (cube) mesh object keyed on location and rotation_euler, linked to the scene and active."""
    data = None
    if mesh:
        data = bpy.data.meshes.new(name + "Mesh")
        v = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
        f = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        data.from_pydata(v, [], f)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    for i, (frame, loc) in enumerate(keys):
        obj.location = loc
        obj.keyframe_insert("location", frame=frame)
        if rotation:
            obj.rotation_euler = (0.3 * i, 0.2 * i, 0.5 * i)
            obj.keyframe_insert("rotation_euler", frame=frame)
    bpy.context.view_layer.objects.active = obj
    return obj


@pytest.fixture
def library(clean_scene, tmp_path):
    """A library .blend holding the keyed mesh object 'Ball' (its mesh and action); yields a function that links
    it into the open file (override=True: as a library override whose action stays linked)."""
    obj = keyed_object()
    path = str(tmp_path / "lib.blend")
    bpy.data.libraries.write(path, {obj}, fake_user=True)
    action, mesh = obj.animation_data.action, obj.data
    bpy.data.objects.remove(obj)
    bpy.data.actions.remove(action)
    bpy.data.meshes.remove(mesh)

    def link(override: bool = False) -> bpy.types.Object:
        with bpy.data.libraries.load(path, link=True) as (_src, dst):
            dst.objects = ["Ball"]
        linked = dst.objects[0]
        bpy.context.scene.collection.objects.link(linked)
        if not override:
            return linked
        local = linked.override_create(remap_local_usages=True)
        bpy.context.view_layer.objects.active = local
        return local

    yield link
    for lib in list(bpy.data.libraries):
        bpy.data.libraries.remove(lib)


LINKED_CALLS = {
    "interpolate_path": lambda k, o: k.interpolate_path(object=o, mode="CATMULL_ROM"),
    "retime_by_arclength": lambda k, o: k.retime_by_arclength(object=o),
    "bake_spring": lambda k, o: k.bake_spring(object=o, frame_start=1, frame_end=30),
    "squash_stretch": lambda k, o: k.squash_stretch(object=o, frame_start=1, frame_end=30),
    "squash_stretch_motion": lambda k, o: k.squash_stretch(object=o, frame_start=1, frame_end=30, axis="MOTION"),
    "rotation_interpolation": lambda k, o: k.rotation_interpolation(object=o),
    "convert_rotation_mode": lambda k, o: k.convert_rotation_mode(object=o, rotation_mode="QUATERNION"),
    "apply_kinegraph": lambda k, o: k.apply_kinegraph(object=o, data_path="location"),
    "add_deformer": lambda k, o: k.add_deformer(object=o, type="TWIST"),
    "add_ffd": lambda k, o: k.add_ffd(object=o),
    "add_effd": lambda k, o: k.add_effd(object=o),
}
KEY_WRITERS = ("interpolate_path", "retime_by_arclength", "bake_spring", "squash_stretch", "rotation_interpolation",
               "convert_rotation_mode", "apply_kinegraph")


@pytest.mark.parametrize("name", sorted(LINKED_CALLS))
def test_linked_object_refused_with_library_named(keyanim, library, name) -> None:
    """Every operator of the issue refuses a linked object (the library's file named) and changes nothing."""
    obj = library()
    before = _fingerprint()
    with pytest.raises(RuntimeError, match=r"linked from library .*lib\.blend"):
        LINKED_CALLS[name](keyanim, obj.name)
    assert _fingerprint() == before


@pytest.mark.parametrize("name", KEY_WRITERS)
def test_override_with_linked_action_refused(keyanim, library, name) -> None:
    """A library override whose action is still linked: the key writers refuse it, naming the action and the
    library, and change nothing (before: success reported, every F-curve left with one key at (0, 0))."""
    obj = library(override=True)
    assert obj.library is None and obj.animation_data.action.library is not None
    before = _fingerprint()
    with pytest.raises(RuntimeError, match=r"action 'BallAction'.*linked from library"):
        LINKED_CALLS[name](keyanim, obj.name)
    assert _fingerprint() == before


@pytest.mark.parametrize("name", ["add_deformer", "add_ffd", "add_effd", "squash_stretch_motion"])
def test_override_modifier_operators_succeed_or_refuse_cleanly(keyanim, library, name) -> None:
    """On a library override (where Blender allows adding modifiers) the modifier operators either work or refuse
    with a message, never a traceback, and a refusal leaves the file as it was."""
    obj = library(override=True)
    before = _fingerprint()
    try:
        LINKED_CALLS[name](keyanim, obj.name)
    except RuntimeError as exc:
        assert "Traceback" not in str(exc) and "NoneType" not in str(exc)
        assert _fingerprint() == before
    else:
        assert any(m.type == "NODES" and m.node_group is not None for m in obj.modifiers)
    after = _fingerprint()
    linked = [key for key in before if not key.endswith("/")]          # keys of linked data end in their library
    assert linked and all(after[key] == before[key] for key in linked)


def test_effd_on_an_override_with_a_linked_mesh_refused(keyanim, library) -> None:
    """add_effd stores its coordinates on the mesh: an override whose mesh is linked is refused, naming it (before:
    the linked mesh was changed in memory)."""
    obj = library(override=True)
    assert obj.data.library is not None
    _refused(lambda: keyanim.add_effd(object=obj), r"mesh 'BallMesh' is linked from library")


def _refused(call, match: str) -> str:
    """Run `call`, expecting a RuntimeError matching `match` and the file unchanged; returns the message."""
    before = _fingerprint()
    with pytest.raises(RuntimeError, match=match) as info:
        call()
    assert "Traceback" not in str(info.value)
    assert _fingerprint() == before
    return str(info.value)


@pytest.mark.parametrize("profile", ["0,nan; 1,1", "0,1; 1,inf", "0,-inf; 1,0", "0,1e39; 1,0"])
def test_barr_profile_not_finite_refused(keyanim, clean_scene, profile) -> None:
    """NaN or inf in a Barr profile string (1e39 overflows float32 to inf) is refused, naming Profile."""
    obj = keyed_object(rotation=False)
    _refused(lambda: keyanim.add_deformer(object=obj, type="TAPER", profile=profile), r"Profile is (nan|inf|-inf)")


@pytest.mark.parametrize("option, value", [("padding", float("nan")), ("padding", float("inf")),
                                           ("factor", float("nan")), ("factor", -float("inf"))])
@pytest.mark.parametrize("kind", ["add_ffd", "add_effd"])
def test_ffd_padding_factor_not_finite_refused(keyanim, clean_scene, kind, option, value) -> None:
    """FFD/EFFD Padding and Factor NaN or inf: refused, naming the property; no cage, mesh or group left."""
    obj = keyed_object(rotation=False)
    _refused(lambda: getattr(keyanim, kind)(object=obj, **{option: value}), rf"{option.title()} is (nan|inf|-inf)")


@pytest.mark.parametrize("given", [0, -3, 1, 100])
def test_ffd_resolution_message_names_the_value_given(keyanim, clean_scene, given) -> None:
    """Resolution 0 or -3 is reported as given, not as 'resolution 1' (the old hard minimum clamped it first)."""
    obj = keyed_object(rotation=False)
    _refused(lambda: keyanim.add_ffd(object=obj, resolution=(4, given, 4)), rf"resolution {given} outside 2\.\.")


def _loc_fcurves(obj):
    compat = module("keyanim_addon.blender.compat")
    return [compat.find_fcurve(obj, "location", i) for i in range(3)]


@pytest.mark.parametrize("name", ["interpolate_path", "retime_by_arclength"])
def test_locked_fcurve_refused(keyanim, clean_scene, name) -> None:
    """A locked location F-curve is not rewritten: refused, naming the channel."""
    obj = keyed_object(rotation=False)
    _loc_fcurves(obj)[1].lock = True
    _refused(lambda: LINKED_CALLS[name](keyanim, obj.name), r"location\[1\] is locked")


@pytest.mark.parametrize("name", ["interpolate_path", "retime_by_arclength"])
def test_fcurve_with_active_modifier_refused(keyanim, clean_scene, name) -> None:
    """An F-curve with an unmuted F-modifier (its keys are not what plays) is refused, naming the modifier; muted,
    it is rewritten."""
    obj = keyed_object(rotation=False)
    mod = _loc_fcurves(obj)[0].modifiers.new("NOISE")
    _refused(lambda: LINKED_CALLS[name](keyanim, obj.name), r"location\[0\] has active modifiers \('Noise'\)")
    mod.mute = True
    LINKED_CALLS[name](keyanim, obj.name)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), 3.4028234663852886e38, 50.0])
def test_interpolate_path_tension_refused(keyanim, clean_scene, value) -> None:
    """Tension NaN, inf, FLT_MAX (how Blender stores inf) or beyond ±10 is refused, naming Tension."""
    obj = keyed_object(rotation=False)
    _refused(lambda: keyanim.interpolate_path(object=obj, mode="HERMITE", tension=value), r"Tension is")


@pytest.mark.parametrize("value", [3.4028234663852886e38, -3.4028234663852886e38, 1e30])
@pytest.mark.parametrize("name", ["interpolate_path", "retime_by_arclength", "bake_spring", "apply_kinegraph"])
def test_keys_at_flt_max_or_huge_refused(keyanim, clean_scene, name, value) -> None:
    """Keys at ±FLT_MAX (stored inf) or near 1e30 are refused, naming the channel and the key (before: accepted;
    a retime moved frame 1 by 3e12 while reporting 'path within 1.4e-11 of its size')."""
    obj = keyed_object(rotation=False)
    fcurve = _loc_fcurves(obj)[2]
    fcurve.keyframe_points[1].co.y = value
    fcurve.keyframe_points[1].handle_left.y = fcurve.keyframe_points[1].handle_right.y = value
    _refused(lambda: LINKED_CALLS[name](keyanim, obj.name), r"location\[2\]: (key|left handle|right handle) 2 has value")


def test_chord_samples_budget(keyanim, clean_scene) -> None:
    """chord_samples=2e9 is refused from the figure before allocating (was a 14.9 GiB MemoryError)."""
    obj = keyed_object(rotation=False)
    msg = _refused(lambda: keyanim.retime_by_arclength(object=obj, method="CHORDS", chord_samples=2_000_000_000),
                   r"Chord Samples: 2,000,000,000 exceeds the limit")
    assert "10,000,000" in msg


@pytest.mark.parametrize("name", ["rotation_interpolation", "convert_rotation_mode"])
def test_rotation_locked_or_huge_refused(keyanim, clean_scene, name) -> None:
    """Rotation keys at FLT_MAX, or a locked rotation F-curve: refused, naming the channel."""
    obj = keyed_object()
    compat = module("keyanim_addon.blender.compat")
    fcurve = compat.find_fcurve(obj, "rotation_euler", 1)
    fcurve.keyframe_points[2].co.y = 3.4028234663852886e38
    _refused(lambda: LINKED_CALLS[name](keyanim, obj.name), r"rotation_euler\[1\]: key 3 has value inf")
    fcurve.keyframe_points[2].co.y = 0.5
    fcurve.lock = True
    _refused(lambda: LINKED_CALLS[name](keyanim, obj.name), r"rotation_euler\[1\] is locked")


def _png_file(path, w: int = 16, h: int = 12) -> str:
    """A small PNG file on disk (its datablock removed again, so an operator loads it from the path)."""
    img = bpy.data.images.new("hostile_png", w, h)
    img.filepath_raw, img.file_format = str(path), "PNG"
    img.save()
    bpy.data.images.remove(img)
    return str(path)


def _huge_png_header(path, w: int, h: int) -> str:
    """A PNG whose header says w x h (no pixel data): only a header reader can tell its size cheaply."""
    import struct
    import zlib

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    chunk = struct.pack(">I", len(ihdr)) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk + struct.pack(">I", 0) + b"IEND" + struct.pack(">I", zlib.crc32(b"IEND")))
    return str(path)


@pytest.fixture
def pngs(clean_scene, tmp_path):
    return _png_file(tmp_path / "a.png"), _png_file(tmp_path / "b.png")


@pytest.mark.parametrize("case", ["missing target", "no rig", "bad spec", "broken target"])
def test_add_image_morph_failure_leaves_no_image(keyanim, pngs, tmp_path, case) -> None:
    """A morph that fails after loading its source (missing or broken target, no rig, bad spec) leaves no image
    datablock behind (before: one or two)."""
    source, target = pngs
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"not a png at all")
    bad_spec = tmp_path / "bad.json"
    bad_spec.write_text('{"method": "feature", "source_lines": [[0, 0]]}')
    options = {"missing target": dict(target_image=str(tmp_path / "gone.png")),
               "no rig": dict(target_image=target),
               "bad spec": dict(target_image=target, spec_path=str(bad_spec)),
               "broken target": dict(target_image=str(broken))}[case]
    _refused(lambda: keyanim.add_image_morph(method="FEATURE", source_image=source, **options), r".")
    assert not bpy.data.images


@pytest.mark.parametrize("case", ["missing target", "bad spec"])
def test_add_morph_rig_failure_leaves_no_image(keyanim, pngs, tmp_path, case) -> None:
    """add_morph_rig failing after loading an image leaves no image, plane or rig behind."""
    source, target = pngs
    bad_spec = tmp_path / "bad.json"
    bad_spec.write_text("{ not json")
    options = {"missing target": dict(target_image=str(tmp_path / "gone.png")),
               "bad spec": dict(target_image=target, spec_path=str(bad_spec))}[case]
    _refused(lambda: keyanim.add_morph_rig(method="MESH", source_image=source, **options), r".")
    assert not bpy.data.images and not bpy.data.objects


def test_huge_image_refused_from_its_header(keyanim, pngs, tmp_path) -> None:
    """A 20000 x 20000 PNG is refused from its header, before Blender decodes it (was 1.85 GB peak), and no image
    datablock is made."""
    huge = _huge_png_header(tmp_path / "huge.png", 20000, 20000)
    msg = _refused(lambda: keyanim.add_image_morph(method="DISSOLVE", source_image=huge, target_image=pngs[1]),
                   r"source image 'huge.png' \(20000x20000\): 400,000,000 pixels exceeds the limit")
    assert "134,217,728" in msg
    assert not bpy.data.images


@pytest.mark.parametrize("frames", [1, -1, 0])
def test_morph_frames_not_clamped(keyanim, pngs, frames) -> None:
    """frames=1, 0 or -1 is refused with the value given (was silently made 2)."""
    _refused(lambda: keyanim.add_image_morph(method="DISSOLVE", source_image=pngs[0], target_image=pngs[1],
                                             frames=frames), rf"Frames is {frames}: the least accepted is 2")


def test_morph_frame_start_far_negative_refused(keyanim, pngs) -> None:
    """frame_start=-1e9 is refused (was: the scene's range moved to 0..0)."""
    scene = bpy.context.scene
    _refused(lambda: keyanim.add_image_morph(method="DISSOLVE", source_image=pngs[0], target_image=pngs[1],
                                             frame_start=-1_000_000_000), r"Start Frame is -1e\+09")
    assert (scene.frame_start, scene.frame_end) == (1, 250)


@pytest.mark.parametrize("option", ["rows", "cols"])
def test_morph_rig_rows_not_clamped(keyanim, pngs, option) -> None:
    """rows=1 (or cols=1) is refused with the value given (was silently made 2)."""
    _refused(lambda: keyanim.add_morph_rig(method="MESH", source_image=pngs[0], target_image=pngs[1],
                                           **{option: 1}), rf"(Rows|Columns) is 1: the least accepted is 2")


def test_bake_spring_on_a_shared_action_names_every_user(keyanim, clean_scene) -> None:
    """bake_spring on one of two objects sharing an action (and slot) changes both; the report says so, naming
    the other user (before: silently)."""
    obj = keyed_object(rotation=False)
    other = bpy.data.objects.new("Twin", None)
    bpy.context.scene.collection.objects.link(other)
    share_action(other, obj)
    keyanim.bake_spring(object=obj, frame_start=1, frame_end=30)
    report = bpy.context.scene.keyanim.last_report
    assert "'Twin' changed too" in report and "shared" in report


def test_spring_bake_of_a_million_frames_refused(keyanim, clean_scene) -> None:
    """A 1,000,000-frame spring bake is refused from its frame count (was minutes with no way to stop it)."""
    obj = keyed_object(rotation=False)
    _refused(lambda: keyanim.bake_spring(object=obj, frame_start=1, frame_end=1_000_000),
             r"Frames: 1,000,000 exceeds the limit of 100,000")


def test_particle_stiffness_budget(keyanim, clean_scene) -> None:
    """stiffness=1e30 is refused from the step count it needs (was a 352 PiB MemoryError)."""
    a, b = keyed_object("A", rotation=False), keyed_object("B", rotation=False)
    b.location.x += 1
    _refused(lambda: keyanim.bake_particles(object=[a, b], springs=True, stiffness=1e30, frame_end=30),
             r"RK4 steps × particles \(Stiffness 1e\+30.*exceeds the limit of 10,000,000")


@pytest.mark.parametrize("kind", ["CAMERA", "EMPTY"])
def test_squash_motion_on_camera_or_empty_refused_without_orphan_group(keyanim, clean_scene, kind) -> None:
    """squash_stretch(axis='MOTION') on a camera or an empty is refused before building its group (was a
    traceback leaving an orphan 'KeyAnim Squash' group)."""
    data = bpy.data.cameras.new("Cam") if kind == "CAMERA" else None
    obj = bpy.data.objects.new("Thing", data)
    bpy.context.scene.collection.objects.link(obj)
    for frame, x in ((1, 0.0), (20, 4.0)):
        obj.location.x = x
        obj.keyframe_insert("location", frame=frame)
    _refused(lambda: keyanim.squash_stretch(object=obj, axis="MOTION", frame_start=1, frame_end=20),
             rf"is a {kind.lower()}, with no geometry")


def test_restore_motion_keeps_the_recipe_when_it_fails(keyanim, clean_scene) -> None:
    """restore_motion with a recipe but no backed-up keys fails and leaves the recipe in place (before: deleted
    it, then failed)."""
    obj = keyed_object(rotation=False)
    obj["keyanim_location"] = {"kind": "SPRING", "frame_start": 1, "frame_end": 30, "static": [0.0, 0.0, 0.0]}
    _refused(lambda: keyanim.restore_motion(object=obj), r"has no keys backed up")
    assert obj["keyanim_location"]["kind"] == "SPRING"


@pytest.mark.parametrize("location", [(float("nan"), 0, 0), (0, float("inf"), 0), (0, 0, -3.4028234663852886e38)])
def test_dh_chain_location_not_finite_refused(keyanim, clean_scene, location) -> None:
    """add_dh_chain at a NaN/inf location is refused, naming Location; no armature is made (was a NaN matrix)."""
    _refused(lambda: keyanim.add_dh_chain(location=location), r"Location is (nan|inf|-inf)")
    assert not bpy.data.armatures


@pytest.mark.parametrize("path, index", [("nope", 0), ("location", 7), ("", 0), ("location", -1)])
def test_write_hermite_keys_path_that_resolves_to_nothing(keyanim, clean_scene, path, index) -> None:
    """write_hermite_keys on a data path that resolves to nothing (or an index beyond it) raises RuntimeError and
    creates no F-curve (before: an F-curve for 'nope' / location[7])."""
    obj = keyed_object(rotation=False)
    _refused(lambda: keyanim.write_hermite_keys(obj, path, index, [1, 10], [0, 1], [0, 0]),
             r"resolves to nothing|out of range|give the path")


def test_write_hermite_keys_on_linked_action_refused(keyanim, library) -> None:
    """write_hermite_keys into an override's linked action is refused, naming the library."""
    obj = library(override=True)
    _refused(lambda: keyanim.write_hermite_keys(obj, "location", 0, [1, 10], [0, 1], [0, 0]),
             r"linked from library")


def test_second_add_ffd_removes_the_cage_it_replaces(keyanim, clean_scene) -> None:
    """A second add_ffd on the same object leaves no unused first cage (nor its mesh) behind, and says so; an
    animated first cage is kept."""
    obj = keyed_object(rotation=False)
    first = keyanim.add_ffd(object=obj)
    first_name, first_mesh = first.name, first.data.name
    second = keyanim.add_ffd(object=obj, resolution=(3, 3, 3))
    assert first_name not in bpy.data.objects and first_mesh not in bpy.data.meshes
    assert second.name in bpy.data.objects
    assert f"({first_name}) is removed" in bpy.context.scene.keyanim.last_report
    second.keyframe_insert("location", frame=1)
    third = keyanim.add_ffd(object=obj, resolution=(2, 2, 2))
    assert second.name in bpy.data.objects and third != second


def _interrupt(*_args, **_kwargs):
    raise KeyboardInterrupt


@pytest.mark.parametrize("bake, core, step", [("bake_spring", "spring", "follow"),
                                              ("bake_particles", "particles", "integrate")])
def test_bake_interrupted_changes_nothing(keyanim, clean_scene, monkeypatch, bake, core, step) -> None:
    """Ctrl-C (KeyboardInterrupt) during a spring bake's or a particle bake's computation: the bake stops and the
    file is as it was (no keys, recipe or contact list)."""
    obj = keyed_object(rotation=False)
    monkeypatch.setattr(module(f"keyanim_addon.core.dynamics.{core}"), step, _interrupt)
    before = _fingerprint()
    with pytest.raises(RuntimeError, match="KeyboardInterrupt"):
        getattr(keyanim, bake)(object=obj, frame_start=1, frame_end=30)
    assert _fingerprint() == before


def test_ctrl_c_while_writing_a_spring_bake_writes_every_channel(keyanim, clean_scene, monkeypatch) -> None:
    """SIGINT arriving while the first of three channels is written is held back until all three (and the recipe)
    are: never a half-written bake."""
    import os
    import signal

    if not callable(signal.getsignal(signal.SIGINT)):
        pytest.skip("SIGINT is handled by Blender itself here")
    obj = keyed_object(rotation=False)
    before = [module("keyanim_addon.blender.keys").read_keys(fc).co.copy() for fc in _loc_fcurves(obj)]
    channels = module("keyanim_addon.blender.dynamics.channels")
    real_write = channels.write

    def write_with_sigint(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        return real_write(*args, **kwargs)

    monkeypatch.setattr(channels, "write", write_with_sigint)
    with pytest.raises(RuntimeError, match="KeyboardInterrupt"):
        keyanim.bake_spring(object=obj, frame_start=1, frame_end=30)
    after = [module("keyanim_addon.blender.keys").read_keys(fc).co for fc in _loc_fcurves(obj)]
    assert all(a.shape != b.shape or not np.allclose(a, b) for a, b in zip(before, after))
    assert "keyanim_location" in obj


REQUIRED = {"kind": "MIN"}
"""Stand-ins for the API's required arguments besides the object (named 'Ball')."""


def _api_calls(keyanim):
    """(operator name, API function, parameter name, the required arguments) for every parameter of every
    operator's API function whose default is not None (None is that parameter's own 'not given')."""
    import inspect

    for name in sorted(n for n in dir(bpy.ops.keyanim) if not n.startswith("_")):
        function = getattr(keyanim, name, None)
        if not callable(function):
            continue
        params = inspect.signature(function).parameters.values()
        required = {p.name: REQUIRED.get(p.name, "Ball") for p in params if p.default is p.empty
                    and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
        for param in params:
            if param.kind in (param.POSITIONAL_OR_KEYWORD, param.KEYWORD_ONLY) and param.default is not None:
                yield name, function, param.name, required


def test_api_functions_given_none_raise_runtime_error(keyanim, clean_scene) -> None:
    """Every API function given None for any one of its parameters raises RuntimeError naming it (never
    SystemError, AttributeError or TypeError) and changes nothing."""
    keyed_object()
    wrong = []
    for name, function, param, required in _api_calls(keyanim):
        before = _fingerprint()
        try:
            function(**{**required, param: None})
        except RuntimeError as exc:
            if param not in str(exc) and "None" not in str(exc):
                wrong.append(f"{name}({param}=None): {exc}")
        except Exception as exc:                       # noqa: BLE001 - the point is which kind it is
            wrong.append(f"{name}({param}=None): {type(exc).__name__}: {exc}")
        else:
            continue
        if _fingerprint() != before:
            wrong.append(f"{name}({param}=None) changed the file")
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("frames, values", [([1, math.nan], [0, 1]), ([1, 10], [0, math.inf]),
                                            ([1, 10], [0, 3.4028234663852886e38]), ([1, 2e6], [0, 1])])
def test_write_hermite_keys_not_finite_refused(keyanim, clean_scene, frames, values) -> None:
    """NaN, inf or FLT_MAX in the frames or values given to write_hermite_keys, or a frame beyond Blender's range,
    raise RuntimeError and write nothing."""
    obj = keyed_object(rotation=False)
    _refused(lambda: keyanim.write_hermite_keys(obj, "location", 0, frames, values, [0, 0]), r"\w")


def test_solve_constraints_on_an_override_with_a_linked_action_refused(keyanim, library) -> None:
    """solve_constraints keys its solution into the object's action: with the action still linked it is refused,
    naming the library (before: the linked action was rewritten in memory)."""
    obj = library(override=True)
    keyanim.add_constraint(obj, "MIN", data_path="location", index=2, value=0.5)
    _refused(lambda: keyanim.solve_constraints(object=obj, frame_start=1, frame_end=10),
             r"action 'BallAction', which is linked from library")


def test_typed_interpolation_on_a_linked_action_refused(keyanim, library) -> None:
    """interpolate_by_type re-keys the object's action: with the action still linked it is refused."""
    obj = library(override=True)
    _refused(lambda: keyanim.interpolate_by_type(object=obj.name), r"action 'BallAction', which is linked")


@pytest.mark.parametrize("call", [lambda k, o: k.path_restore(object=o), lambda k, o: k.rotation_restore(object=o),
                                  lambda k, o: k.remove_kinegraph(object=o, data_path="location")],
                         ids=["path_restore", "rotation_restore", "remove_kinegraph"])
def test_restores_into_a_linked_action_refused(keyanim, library, call) -> None:
    """The restore tools write the backed-up keys back into the action: a linked one is refused, naming it."""
    obj = library(override=True)
    _refused(lambda: call(keyanim, obj.name), r"action 'BallAction'.*linked from library")

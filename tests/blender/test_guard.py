"""The guard layer itself (keyanim_addon.blender.guard, issue 21): each check refuses what it should with the
property's name and the value, lets the rest through, and the rollback removes exactly the datablocks made."""

from __future__ import annotations

import math
import struct
import zlib

import bpy
import numpy as np
import pytest

from .conftest import module, share_action

FLT_MAX = 3.4028234663852886e38


@pytest.fixture
def guard(clean_scene):
    return module("keyanim_addon.blender.guard")


@pytest.mark.parametrize("value, shown", [(math.nan, "nan"), (math.inf, "inf"), (-math.inf, "-inf"),
                                          (FLT_MAX, "inf"), (-FLT_MAX, "-inf"), ([1.0, math.nan], "nan")])
def test_finite_refuses_nan_inf_and_flt_max(guard, value, shown) -> None:
    with pytest.raises(guard.GuardError, match=rf"^Tension is {shown}: give a finite number$"):
        guard.finite("Tension", value)


@pytest.mark.parametrize("value", [None, "1", object()])
def test_finite_refuses_non_numbers(guard, value) -> None:
    with pytest.raises(guard.GuardError, match=r"Tension=.*: give a number"):
        guard.finite("Tension", value)


def test_finite_range_and_pass_through(guard) -> None:
    assert guard.finite("Tension", 0.5, -1, 1) == 0.5
    assert guard.finite("Gravity", [0.0, -9.81, 1e30]) == [0.0, -9.81, 1e30]
    with pytest.raises(guard.GuardError, match=r"Rows is 1: the least accepted is 2"):
        guard.finite("Rows", 1, lo=2)
    with pytest.raises(guard.GuardError, match=r"Rows is 2000: the most accepted is 1000"):
        guard.finite("Rows", 2000, hi=1000)


def test_budget_names_the_figure(guard) -> None:
    guard.budget("Chord Samples", 10, 100)
    with pytest.raises(guard.GuardError, match=r"^Chord Samples: 2,000,000,000 pixels exceeds the limit of "
                                               r"10,000,000 pixels$"):
        guard.budget("Chord Samples", 2e9, 1e7, "pixels")


def test_frame_range(guard) -> None:
    assert guard.frame_range(1, 2) == (1, 2)
    with pytest.raises(guard.GuardError, match=r"Frame Start is -1e\+09: the least accepted is -1048574"):
        guard.frame_range(-1e9, 10)
    with pytest.raises(guard.GuardError, match=r"covers fewer than 2 frames"):
        guard.frame_range(5, 5)


def _keyed(name: str = "Keyed") -> bpy.types.Object:
    obj = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(obj)
    for frame, x in ((1, 0.0), (10, 2.0)):
        obj.location.x = x
        obj.keyframe_insert("location", index=0, frame=frame)
    return obj


def test_writable_and_finite_keys(guard) -> None:
    obj = _keyed()
    fcurve = module("keyanim_addon.blender.compat").find_fcurve(obj, "location", 0)
    guard.keyed(obj, [fcurve])
    fcurve.lock = True
    with pytest.raises(guard.GuardError, match=r"F-curve location\[0\] is locked"):
        guard.writable_fcurves([fcurve])
    fcurve.lock = False
    fcurve.modifiers.new("NOISE").mute = True
    guard.writable_fcurves([fcurve])                    # a muted modifier changes nothing that plays
    fcurve.modifiers.new("ENVELOPE")
    with pytest.raises(guard.GuardError, match=r"has active modifiers \('Envelope'\)"):
        guard.writable_fcurves([fcurve])
    guard.writable_fcurves([fcurve], allow_modifiers=True)
    fcurve.keyframe_points[1].co.x = 2e6
    with pytest.raises(guard.GuardError, match=r"key 2 has frame 2e\+06; keys must be finite \(±1048574 frames\)"):
        guard.finite_keys([fcurve])


def test_action_users_and_shared_note(guard) -> None:
    obj = _keyed("One")
    assert guard.action_users(obj.animation_data.action) == [obj]
    assert guard.shared_note(obj) == ""
    twin = share_action(bpy.data.objects.new("Two", None), obj)
    nla = bpy.data.objects.new("Three", None)
    nla.animation_data_create()
    nla.animation_data.nla_tracks.new().strips.new("s", 1, obj.animation_data.action)
    assert set(guard.action_users(obj.animation_data.action)) == {obj, twin, nla}
    assert "'Two' changed too" in guard.shared_note(obj)


def test_shared_note_searches_only_when_another_holds_the_action(guard, monkeypatch) -> None:
    """An action held by one object (and a fake user) is not searched for other users: the search (on 4.3 a walk
    over bpy.data) runs only when Action.users counts another holder; with a second object it runs and names it."""
    compat = module("keyanim_addon.blender.compat")
    obj = _keyed("Alone")
    obj.animation_data.action.use_fake_user = True
    searched = []
    real_slot_users, real_action_users = compat.slot_users, guard.action_users
    monkeypatch.setattr(compat, "slot_users", lambda *a: searched.append("slot") or real_slot_users(*a))
    monkeypatch.setattr(guard, "action_users", lambda *a: searched.append("action") or real_action_users(*a))
    assert guard.shared_action(obj) == [] and guard.shared_note(obj) == "" and searched == []
    twin = share_action(bpy.data.objects.new("Twin", None), obj)
    assert guard.shared_action(obj) == [twin] and searched


def test_animatable(guard) -> None:
    obj = _keyed()
    guard.animatable(obj, "location", 2)
    guard.animatable(obj, "hide_render", 0)
    with pytest.raises(guard.GuardError, match="resolves to nothing"):
        guard.animatable(obj, "location.nope", 0)
    with pytest.raises(guard.GuardError, match=r"index 3 is out of range for 'location' .* \(0 to 2\)"):
        guard.animatable(obj, "location", 3)


def test_rollback_removes_only_what_was_made(guard) -> None:
    kept = bpy.data.meshes.new("kept")
    with pytest.raises(KeyError):
        with guard.rollback():
            bpy.data.meshes.new("new mesh")
            bpy.data.images.new("new image", 4, 4)
            bpy.data.node_groups.new("new group", "GeometryNodeTree")
            raise KeyError("fail")
    assert list(bpy.data.meshes) == [kept]
    assert not bpy.data.images and not bpy.data.node_groups
    with guard.rollback() as rb:                        # no exception: nothing removed
        bpy.data.meshes.new("second")
        assert [i.name for i in rb.created()] == ["second"]
    assert len(bpy.data.meshes) == 2


def test_atomic_reports_value_errors_and_undoes(guard) -> None:
    reports = []

    class Op:
        def report(self, level, text):
            reports.append((level, text))

    @guard.atomic
    def failing(self, context):
        bpy.data.meshes.new("leftover")
        guard.finite("Padding", math.nan)

    @guard.atomic
    def cancelling(self, context):
        bpy.data.images.new("leftover", 2, 2)
        return {"CANCELLED"}

    assert failing(Op(), None) == {"CANCELLED"}
    assert reports == [({"ERROR"}, "Padding is nan: give a finite number")]
    assert cancelling(Op(), None) == {"CANCELLED"}
    assert not bpy.data.meshes and not bpy.data.images


def test_custom_props_put_back(guard) -> None:
    obj = _keyed()
    obj["recipe"] = {"kind": "SPRING", "static": [1.0, 2.0]}
    saved = guard.custom_props(obj)
    del obj["recipe"]
    obj["other"] = 3
    guard.put_back_props(obj, saved)
    assert obj["recipe"].to_dict() == {"kind": "SPRING", "static": [1.0, 2.0]} and "other" not in obj


def test_image_header_sizes(guard, tmp_path) -> None:
    """PNG, JPEG and BMP sizes from their headers (files Blender wrote), a made-up 20000 x 20000 PNG header, and
    None for what is not an image."""
    img = bpy.data.images.new("sized", 37, 23)
    for fmt, ext in (("PNG", "png"), ("JPEG", "jpg"), ("BMP", "bmp")):
        img.filepath_raw, img.file_format = str(tmp_path / f"i.{ext}"), fmt
        img.save()
        assert guard.image_header_size(str(tmp_path / f"i.{ext}")) == (37, 23), fmt
    ihdr = struct.pack(">IIBBBBB", 20000, 20000, 8, 2, 0, 0, 0)
    (tmp_path / "huge.png").write_bytes(b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + ihdr
                                        + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr)))
    assert guard.image_header_size(str(tmp_path / "huge.png")) == (20000, 20000)
    with pytest.raises(guard.GuardError, match=r"\(20000x20000\): 400,000,000 pixels exceeds"):
        guard.image_budget("source", str(tmp_path / "huge.png"))
    (tmp_path / "text.png").write_text("hello")
    assert guard.image_header_size(str(tmp_path / "text.png")) is None
    assert guard.image_header_size(str(tmp_path / "missing.png")) is None


def test_fingerprint_sees_key_and_matrix_changes_and_nan(guard) -> None:
    obj = _keyed()
    before = guard.fingerprint()
    assert guard.fingerprint() == before
    obj.location.y = math.nan                           # NaN compares unequal to itself: bytes do not
    nan_state = guard.fingerprint()
    assert nan_state != before and guard.fingerprint() == nan_state
    fcurve = module("keyanim_addon.blender.compat").find_fcurve(obj, "location", 0)
    fcurve.keyframe_points[0].co.y = 0.5
    assert guard.fingerprint() != nan_state
    assert np.isfinite(fcurve.keyframe_points[0].co.y)

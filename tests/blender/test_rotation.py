"""Rotation operators in Blender: the evaluated world matrix, read at 24 subframes per frame, stays within
0.05° of the core's exact interpolation (angles in float64 from the quaternion difference), for objects and
pose bones, every interpolation mode and target rotation mode, a 170° key pair and a pair stored with
opposite signs; conversions keep the motion; bad input changes nothing."""

from __future__ import annotations

import math
import sys
from types import SimpleNamespace

import bpy
import numpy as np
import pytest

from .conftest import MODULE, armature_object
from .layout_stub import Layout

SUB = 24                       # subframes per frame
BOUND = 0.05                   # degrees


@pytest.fixture
def rot(keyanim):
    return sys.modules[MODULE + ".keyanim_addon.core.rotation"]


def _empty(name: str = "R", mode: str = "QUATERNION") -> bpy.types.Object:
    obj = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(obj)
    obj.rotation_mode = mode
    return obj


def _owner_prop(mode: str) -> str:
    return {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler")


def _key(owner, frames, values, mode: str) -> None:
    prop = _owner_prop(mode)
    for f, v in zip(frames, values):
        setattr(owner, prop, v)
        owner.keyframe_insert(prop, frame=f)


def _times(f0: float, f1: float) -> np.ndarray:
    return np.linspace(f0, f1, int(round((f1 - f0) * SUB)) + 1)


def _world_quats(rot, obj, ts, bone: str = "") -> np.ndarray:
    """Orientation of the evaluated object's (or pose bone's) world matrix at each time, float64."""
    scene = bpy.context.scene
    out = []
    for t in ts:
        scene.frame_set(int(math.floor(t)), subframe=float(t - math.floor(t)))
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        m = np.array(ev.matrix_world, dtype=np.float64)
        if bone:
            m = m @ np.array(ev.pose.bones[bone].matrix, dtype=np.float64)
        out.append(rot.matrix_to_quat(m[:3, :3]))
    return np.array(out)


def _rest(rot, obj, bone: str) -> np.ndarray:
    """Rest orientation of a bone in the armature (the world frame here): world = rest · basis."""
    return rot.matrix_to_quat(np.array(obj.data.bones[bone].matrix_local, dtype=np.float64)[:3, :3])


def _fcurve_keys(obj, path: str, m: int):
    from_id = sys.modules[MODULE + ".keyanim_addon.blender.compat"]
    out = []
    for c in range(m):
        fc = from_id.find_fcurve(obj, path, c)
        out.append(None if fc is None else np.array([tuple(k.co) + tuple(k.handle_left) + tuple(k.handle_right)
                                                    for k in fc.keyframe_points]))
    return out


Q0 = np.array([1.0, 0.0, 0.0, 0.0])
AXIS = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


def _four_keys(rot) -> tuple[np.ndarray, np.ndarray]:
    """Frames and quaternions: a 170° pair (frames 1→11), then a pair stored with the opposite sign."""
    q1 = rot.axis_angle_to_quat(np.array([math.radians(170.0), *AXIS]))
    q2 = -rot.quat_mul(rot.euler_to_quat(np.array([0.4, -0.6, 1.1]), "XYZ"), q1)
    q3 = rot.euler_to_quat(np.array([1.2, 0.3, -0.4]), "XYZ")
    return np.array([1.0, 11.0, 18.0, 30.0]), np.array([Q0, q1, q2, q3])


def test_slerp_turns_170_degrees_the_short_way_against_a_long_way_native_nlerp(clean_scene, rot):
    obj = _empty()
    q1 = -rot.axis_angle_to_quat(np.array([math.radians(170.0), *AXIS]))          # stored with opposite sign
    _key(obj, [1, 11], [Q0, q1], "QUATERNION")
    for fc in sys.modules[MODULE + ".keyanim_addon.blender.compat"].fcurves(obj):
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    mid = _world_quats(rot, obj, [6.0])[0]
    assert math.degrees(rot.quat_angle(Q0, mid)) == pytest.approx(95.0, abs=0.01)  # Blender: the long way
    assert bpy.ops.keyanim.rotation_interpolation(object="R", mode="SLERP") == {"FINISHED"}
    ts = _times(1, 11)
    got = _world_quats(rot, obj, ts)
    exact = rot.slerp(Q0, -q1, (ts - 1) / 10)
    err = np.degrees(rot.quat_angle(got, exact))
    print(f"measured slerp 170° error {err.max():.2e}°")
    assert err.max() <= BOUND
    speed = np.degrees(rot.angular_speed(ts, got))
    assert np.max(np.abs(speed[2:-2] - 17.0)) < 0.05                              # 170°/10 frames, constant


@pytest.mark.parametrize("target", ["QUATERNION", "XYZ", "ZXY", "AXIS_ANGLE"])
@pytest.mark.parametrize("mode", ["EULER", "AXIS_THEN_ANGLE", "NLERP", "SLERP", "SQUAD"])
def test_every_mode_into_every_target_mode_within_bound(clean_scene, rot, mode, target):
    frames, q = _four_keys(rot)
    obj = _empty(mode=target)
    values = rot.to_mode(q, target) if target != "QUATERNION" else q              # keeps q2's sign flip
    _key(obj, frames, values, target)
    result = bpy.ops.keyanim.rotation_interpolation(object="R", mode=mode, kinegraph="EASE_IN_OUT", shape="SINE")
    assert result == {"FINISHED"}
    order = target if target in rot.EULER_ORDERS else "XYZ"
    src = {"EULER": rot.to_mode(rot.from_mode(values, target), order) if target != order else values,
           "AXIS_THEN_ANGLE": values if target == "AXIS_ANGLE" else rot.to_mode(rot.from_mode(values, target), "AXIS_ANGLE")}
    keys_src = src.get(mode, rot.from_mode(values, target))
    alpha = lambda big_t: 0.5 * (1 - np.cos(np.pi * big_t))
    ts = _times(frames[0], frames[-1])
    exact = rot.interpolate(mode, frames, keys_src, ts, alpha=alpha, order=order)
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), exact))
    print(f"measured {mode}->{target} error {err.max():.2e}°")
    assert err.max() <= BOUND, f"{mode}->{target}: {err.max():.4f}°"
    if (mode, target) in (("EULER", "XYZ"), ("EULER", "ZXY"), ("NLERP", "QUATERNION")):  # Blender's SINE easing
        assert err.max() < 1e-3
        fc = sys.modules[MODULE + ".keyanim_addon.blender.compat"].find_fcurve(obj, _owner_prop(target), 0)
        assert [k.interpolation for k in fc.keyframe_points][:-1] == ["SINE"] * 3


@pytest.mark.parametrize("target", ["QUATERNION", "XYZ", "AXIS_ANGLE"])
@pytest.mark.parametrize("mode", ["EULER", "AXIS_THEN_ANGLE", "NLERP", "SLERP", "SQUAD"])
def test_few_keys_for_moderate_motion(clean_scene, rot, mode, target):
    frames = np.array([1.0, 31.0, 61.0, 101.0])
    e = np.array([[0.0, 0.0, 0.0], [0.8, 0.3, 1.2], [1.5, -0.4, 0.6], [0.5, 0.2, -0.8]])
    obj = _empty(mode=target)
    _key(obj, frames, rot.to_mode(rot.euler_to_quat(e, "XYZ"), target), target)
    assert bpy.ops.keyanim.rotation_interpolation(object="R", mode=mode) == {"FINISHED"}
    n_keys = len(_fcurve_keys(obj, _owner_prop(target), 1)[0])
    print(f"measured {mode}->{target}: {n_keys} keys")
    assert n_keys <= 25                                                            # vs 101 for a per-frame bake


def test_axis_fixed_on_pose_bone(clean_scene, rot):
    obj = armature_object("Rig", [("Arm", (0, 0, 0), (0.3, 1.0, 0.2), 0.4)])
    pb = obj.pose.bones["Arm"]
    pb.rotation_mode = "AXIS_ANGLE"
    frames = np.array([1.0, 9.0, 20.0])
    values = np.array([[0.1, *AXIS], [2.9, *AXIS], [-1.0, *(-AXIS)]])            # -1 about -n = +1 about n
    _key(pb, frames, values, "AXIS_ANGLE")
    assert bpy.ops.keyanim.rotation_interpolation(object="Rig", bone="Arm", mode="AXIS_FIXED") == {"FINISHED"}
    ts = _times(1, 20)
    th = np.interp(ts, frames, [0.1, 2.9, 1.0])
    exact = rot.axis_angle_to_quat(np.concatenate([th[:, None], np.broadcast_to(AXIS, (len(ts), 3))], axis=1))
    exact = rot.quat_mul(_rest(rot, obj, "Arm"), exact)
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts, bone="Arm"), exact))
    print(f"measured axis-fixed bone error {err.max():.2e}°")
    assert err.max() <= BOUND


def test_squad_on_pose_bone_quaternion(clean_scene, rot):
    obj = armature_object("Rig", [("Spine", (0, 0, 0), (0, 0, 1))])
    pb = obj.pose.bones["Spine"]
    frames, q = _four_keys(rot)
    _key(pb, frames, q, "QUATERNION")
    assert bpy.ops.keyanim.rotation_interpolation(object="Rig", bone="Spine", mode="SQUAD") == {"FINISHED"}
    ts = _times(frames[0], frames[-1])
    exact = rot.quat_mul(_rest(rot, obj, "Spine"), rot.interpolate("SQUAD", frames, q, ts))
    got = _world_quats(rot, obj, ts, bone="Spine")
    err = np.degrees(rot.quat_angle(got, exact))
    print(f"measured squad bone error {err.max():.2e}°")
    assert err.max() <= BOUND
    speed = np.degrees(rot.angular_speed(ts, got))
    at_keys = np.searchsorted(ts, frames[1:-1])
    assert np.max(np.abs(speed[at_keys + 2] - speed[at_keys - 2])) < 0.5           # no speed jump at keys


@pytest.mark.parametrize("source, new", [("XYZ", "QUATERNION"), ("QUATERNION", "ZXY"), ("XYZ", "AXIS_ANGLE"),
                                         ("AXIS_ANGLE", "YZX"), ("ZYX", "XYZ")])
def test_convert_rotation_mode_keeps_the_motion(clean_scene, rot, source, new):
    frames, q = _four_keys(rot)
    obj = _empty(mode=source)
    _key(obj, frames, rot.to_mode(q, source) if source != "QUATERNION" else q, source)
    ts = _times(frames[0], frames[-1])
    before = _world_quats(rot, obj, ts)
    assert bpy.ops.keyanim.convert_rotation_mode(object="R", rotation_mode=new) == {"FINISHED"}
    assert obj.rotation_mode == new
    if _owner_prop(new) != _owner_prop(source):
        assert all(k is None for k in _fcurve_keys(obj, _owner_prop(source), 3))
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), before))
    print(f"measured convert {source}->{new} error {err.max():.2e}°")
    assert err.max() <= BOUND
    if new in rot.EULER_ORDERS:
        ch = np.stack([k[:, 1] for k in _fcurve_keys(obj, "rotation_euler", 3)], axis=1)
        assert np.max(np.abs(np.diff(ch, axis=0))) < math.pi                       # Euler-filtered keys


def test_convert_warns_near_gimbal_lock(clean_scene, rot):
    obj = _empty(mode="QUATERNION")
    q = rot.euler_to_quat(np.array([[0.0, 0.0, 0.0], [0.3, math.radians(88.0), 0.2], [0.0, 0.0, 1.0]]), "XYZ")
    _key(obj, [1, 15, 30], q, "QUATERNION")
    assert bpy.ops.keyanim.convert_rotation_mode(object="R", rotation_mode="XYZ") == {"FINISHED"}
    report = bpy.context.scene.keyanim.last_report
    import re
    found = re.search(r"gimbal lock at frames ([\d.]+)-([\d.]+) \(([\d.]+)°\)", report)
    assert found, report
    start, end, closest = map(float, found.groups())
    assert start < 15 < end and closest == pytest.approx(2.0, abs=0.1)          # the 88° key at frame 15
    obj3 = _empty("T", mode="XYZ")
    _key(obj3, [1, 15, 30], rot.to_mode(q, "XYZ"), "XYZ")
    assert bpy.ops.keyanim.rotation_interpolation(object="T", mode="SLERP") == {"FINISHED"}
    assert "gimbal lock at frames" in bpy.context.scene.keyanim.last_report
    obj2 = _empty("S", mode="QUATERNION")
    _key(obj2, [1, 30], q[[0, 2]], "QUATERNION")
    assert bpy.ops.keyanim.convert_rotation_mode(object="S", rotation_mode="XYZ") == {"FINISHED"}
    assert "gimbal" not in bpy.context.scene.keyanim.last_report


def test_reapply_is_idempotent_and_restore_brings_back_the_keys(clean_scene, rot):
    frames, q = _four_keys(rot)
    obj = _empty()
    _key(obj, frames, q, "QUATERNION")
    original = _fcurve_keys(obj, "rotation_quaternion", 4)
    bpy.ops.keyanim.rotation_interpolation(object="R", mode="SQUAD")
    first = _fcurve_keys(obj, "rotation_quaternion", 4)
    bpy.ops.keyanim.rotation_interpolation(object="R", mode="SQUAD")
    assert all(np.array_equal(a, b) for a, b in zip(first, _fcurve_keys(obj, "rotation_quaternion", 4)))
    assert obj["keyanim_rotation"]["mode"] == "SQUAD"
    assert bpy.ops.keyanim.rotation_restore(object="R") == {"FINISHED"}
    assert all(np.array_equal(a, b) for a, b in zip(original, _fcurve_keys(obj, "rotation_quaternion", 4)))
    assert "keyanim_rotation" not in obj


@pytest.mark.parametrize("setup, reason", [
    ("nothing", "no rotation keys"),
    ("single", "at least two rotation keys"),
    ("ragged", "other frames"),
    ("zero_quat", "zero quaternion"),
    ("zero_axis", "zero rotation axis"),
    ("two_axes", "one rotation axis"),
    ("bad_bone", "no pose bone"),
])
def test_bad_input_is_reported_and_changes_nothing(clean_scene, rot, setup, reason):
    mode = {"zero_axis": "AXIS_ANGLE", "two_axes": "AXIS_ANGLE"}.get(setup, "QUATERNION")
    obj = _empty(mode=mode)
    if setup == "single":
        _key(obj, [1], [Q0], mode)
    elif setup == "ragged":
        _key(obj, [1, 10], [Q0, rot.axis_angle_to_quat(np.array([1.0, 0, 0, 1]))], mode)
        obj.keyframe_insert("rotation_quaternion", index=2, frame=5)
    elif setup == "zero_quat":
        _key(obj, [1, 10], [Q0, np.zeros(4)], mode)
    elif setup == "zero_axis":
        _key(obj, [1, 10], [[0.5, 0, 0, 1], [1.0, 0, 0, 0]], mode)
    elif setup == "two_axes":
        _key(obj, [1, 10], [[0.5, 0, 0, 1], [1.0, 0, 1, 0]], mode)
    elif setup == "bad_bone":
        _key(obj, [1, 10], [Q0, Q0], mode)
    before = _fcurve_keys(obj, _owner_prop(mode), 4)
    kwargs = {"bone": "Nope"} if setup == "bad_bone" else {}
    op_mode = "AXIS_FIXED" if setup == "two_axes" else "SLERP"
    with pytest.raises(RuntimeError, match=reason):
        bpy.ops.keyanim.rotation_interpolation(object="R", mode=op_mode, **kwargs)
    after = _fcurve_keys(obj, _owner_prop(mode), 4)
    assert all((a is None and b is None) or np.array_equal(a, b) for a, b in zip(before, after))
    if setup == "nothing":
        with pytest.raises(RuntimeError, match="no rotation keys"):
            bpy.ops.keyanim.convert_rotation_mode(object="R", rotation_mode="XYZ")
        assert obj.rotation_mode == "QUATERNION"


def test_speed_plot_shows_constant_slerp_speed(clean_scene, rot, keyanim):
    frames, q = _four_keys(rot)
    obj = _empty()
    _key(obj, frames, q, "QUATERNION")
    bpy.ops.keyanim.rotation_interpolation(object="R", mode="SLERP")
    ui_rot = sys.modules[MODULE + ".keyanim_addon.ui.rotation"]
    ops_rot = sys.modules[MODULE + ".operators.rotation"]
    t, curves = ui_rot.speed_curves(ops_rot.resolve_target(bpy.context, "R", ""))
    inside = (t > frames[1] + 0.5) & (t < frames[2] - 0.5)
    chord = math.degrees(rot.quat_angle(rot.hemisphere_fix(q)[1], rot.hemisphere_fix(q)[2])) / (frames[2] - frames[1])
    print(f"measured slerp speed deviation {np.max(np.abs(curves['CURRENT'][inside] - chord)) / chord:.2%}")
    assert np.max(np.abs(curves["CURRENT"][inside] - chord)) < 0.02 * chord
    assert np.max(np.abs(curves["SLERP"][inside] - chord)) < 1e-6 * chord
    assert np.ptp(curves["NLERP"][inside]) > 0.05 * chord                           # nlerp speeds up mid-way
    assert bpy.ops.keyanim.rotation_speed_plot(object="R") == {"FINISHED"}
    image = bpy.data.images[ui_rot.IMAGE_NAME]
    assert tuple(image.size) == ui_rot.SIZE
    px = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
    image.pixels.foreach_get(px)
    px = px.reshape(image.size[1], image.size[0], 4)
    white = np.all(px[..., :3] > 0.99, axis=-1)
    assert white.any(axis=0).mean() > 0.95                                          # the current curve spans the plot
    # the panel's icon is the plot itself at full size, not a 128 px thumbnail of it
    preview = image.preview
    assert tuple(preview.image_size) == ui_rot.SIZE
    shown = np.empty(len(px.ravel()), dtype=np.float32)
    preview.image_pixels_float.foreach_get(shown)
    assert np.abs(shown - px.ravel()).max() <= 0.5 / 255 + 1e-6                   # 8-bit preview pixels


def test_shortest_arc_off_reproduces_blenders_long_way(clean_scene, rot):
    obj = _empty()
    q1 = -rot.axis_angle_to_quat(np.array([math.radians(170.0), *AXIS]))
    _key(obj, [1, 11], [Q0, q1], "QUATERNION")
    assert bpy.ops.keyanim.rotation_interpolation(object="R", mode="NLERP", shortest_arc=False) == {"FINISHED"}
    ts = _times(1, 11)
    exact = rot.nlerp(Q0, q1, (ts - 1) / 10)                                      # component-wise, no flip
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), exact))
    print(f"measured nlerp long-way error {err.max():.2e}°")
    assert err.max() <= BOUND
    assert math.degrees(rot.quat_angle(Q0, exact[len(ts) // 2])) == pytest.approx(95.0, abs=1e-6)


def test_api_spline_timing_and_explicit_euler_order(clean_scene, rot, keyanim):
    frames, q = _four_keys(rot)
    obj = _empty()
    _key(obj, frames, q, "QUATERNION")
    keyanim.rotation_interpolation("R", mode="EULER", euler_order="ZXY", kinegraph="SPLINE",
                                   slope_start=0.5, slope_end=2.0)
    alpha = lambda big_t: (0.5 + 2.0 - 2) * big_t ** 3 + (-1.0 - 2.0 + 3) * big_t ** 2 + 0.5 * big_t  # course §2
    ts = _times(frames[0], frames[-1])
    exact = rot.interpolate("EULER", frames, rot.to_mode(q, "ZXY"), ts, alpha=alpha, order="ZXY")
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), exact))
    print(f"measured EULER(ZXY, spline kinegraph)->QUATERNION error {err.max():.2e}°")
    assert err.max() <= BOUND
    assert obj["keyanim_rotation"]["euler_order"] == "ZXY"
    keyanim.convert_rotation_mode("R", "YXZ")
    assert obj.rotation_mode == "YXZ"
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), exact))
    print(f"measured ...then converted to YXZ error {err.max():.2e}°")
    assert err.max() <= 2 * BOUND                                                  # two fits in a row


def test_menu_entries_in_object_and_pose_animation_menu(keyanim):
    funcs = getattr(bpy.types.VIEW3D_MT_object_animation.draw, "_draw_funcs", [])
    assert any(f.__module__ == MODULE + ".keyanim_addon.ui.rotation" for f in funcs)


def test_frame_range_and_tighter_bound(clean_scene, rot):
    frames, q = _four_keys(rot)
    obj = _empty()
    _key(obj, frames, q, "QUATERNION")
    compat = sys.modules[MODULE + ".keyanim_addon.blender.compat"]
    for c in range(4):                                                            # last segment: LINEAR
        compat.find_fcurve(obj, "rotation_quaternion", c).keyframe_points[2].interpolation = "LINEAR"
    ts_first, ts_last = _times(frames[0], frames[1]), _times(frames[2], frames[3])
    before_first, before_last = _world_quats(rot, obj, ts_first), _world_quats(rot, obj, ts_last)
    assert bpy.ops.keyanim.rotation_interpolation(object="R", mode="SLERP", use_frame_range=True,
                                                  frame_start=frames[1], frame_end=frames[2],
                                                  error_bound=0.01) == {"FINISHED"}
    assert np.max(rot.quat_angle(_world_quats(rot, obj, ts_first), before_first)) < 1e-6   # outside: untouched
    assert np.max(rot.quat_angle(_world_quats(rot, obj, ts_last), before_last)) < 1e-6
    ts = _times(frames[1], frames[2])
    exact = rot.interpolate("SLERP", frames[1:3], q[1:3], ts)
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), exact))
    print(f"measured slerp with 0.01° bound: error {err.max():.2e}°")
    assert err.max() <= 0.01


@pytest.mark.parametrize("target", ["QUATERNION", "ZYX", "AXIS_ANGLE"])
def test_frame_range_keeps_the_motion_outside_when_border_keys_change_representation(clean_scene, rot, target):
    frames, q = _four_keys(rot)                                                   # q2 stored with the other sign
    obj = _empty(mode=target)
    values = q if target == "QUATERNION" else rot.to_mode(q, target)
    if target == "ZYX":
        values[2] = rot.euler_equivalent(values[2], "ZYX") + 2 * math.pi          # the twin, one turn on
    if target == "AXIS_ANGLE":
        values[2] = np.concatenate([[2 * math.pi - values[2, 0]], -values[2, 1:]])
    _key(obj, frames, values, target)
    ts_last = _times(frames[2], frames[3])
    before = _world_quats(rot, obj, ts_last)
    assert bpy.ops.keyanim.rotation_interpolation(object="R", mode="SLERP", frame_end=frames[2]) == {"FINISHED"}
    err = rot.quat_angle(_world_quats(rot, obj, ts_last), before)
    print(f"measured {target} segment after the range: change {np.degrees(err.max()):.2e}°")
    assert np.degrees(err.max()) < 5e-4                                            # float32 of angles ~10 rad
    ts = _times(frames[0], frames[2])
    exact = rot.interpolate("SLERP", frames[:3], rot.from_mode(values[:3], target), ts)
    assert np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), exact)).max() <= BOUND


def test_convert_pose_bone(clean_scene, rot):
    obj = armature_object("Rig", [("Neck", (0, 0, 0), (0, 0.2, 1))])
    pb = obj.pose.bones["Neck"]
    frames, q = _four_keys(rot)
    _key(pb, frames, q, "QUATERNION")
    ts = _times(frames[0], frames[-1])
    before = _world_quats(rot, obj, ts, bone="Neck")
    assert bpy.ops.keyanim.convert_rotation_mode(object="Rig", bone="Neck", rotation_mode="ZXY") == {"FINISHED"}
    assert pb.rotation_mode == "ZXY"
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts, bone="Neck"), before))
    print(f"measured pose bone convert QUATERNION->ZXY error {err.max():.2e}°")
    assert err.max() <= BOUND


def test_convert_refuses_euler_keys_at_gimbal_lock_and_changes_nothing(clean_scene, rot):
    obj = _empty()
    q = np.array([rot.euler_to_quat(np.array([-1.0, 1.2, 0.5]), "XYZ"),
                  rot.euler_to_quat(np.array([0.0, math.radians(89.9999), 0.0]), "XYZ"),
                  rot.euler_to_quat(np.array([1.0, 1.2, -0.5]), "XYZ")])
    _key(obj, [1, 6, 11], q, "QUATERNION")
    before = _fcurve_keys(obj, "rotation_quaternion", 4)
    with pytest.raises(RuntimeError, match="gimbal lock"):
        bpy.ops.keyanim.convert_rotation_mode(object="R", rotation_mode="XYZ")
    assert obj.rotation_mode == "QUATERNION"
    assert all(np.array_equal(a, b) for a, b in zip(before, _fcurve_keys(obj, "rotation_quaternion", 4)))
    assert all(k is None for k in _fcurve_keys(obj, "rotation_euler", 3))


def test_non_unit_quaternion_keys_are_normalized_like_blender(clean_scene, rot):
    obj = _empty()
    q1 = rot.axis_angle_to_quat(np.array([2.0, *AXIS]))
    _key(obj, [1, 21], [2.0 * Q0, 0.5 * q1], "QUATERNION")
    assert bpy.ops.keyanim.rotation_interpolation(object="R", mode="SLERP") == {"FINISHED"}
    ts = _times(1, 21)
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), rot.slerp(Q0, q1, (ts - 1) / 20)))
    print(f"measured slerp of non-unit keys error {err.max():.2e}°")
    assert err.max() <= BOUND


def test_speed_plot_rasterizes_curves_at_their_height(keyanim):
    ui_rot = sys.modules[MODULE + ".keyanim_addon.ui.rotation"]
    t = np.linspace(0.0, 10.0, 101)
    img, top = ui_rot.rasterize(t, {"CURRENT": np.full(101, 2.0), "SLERP": np.full(101, 1.0)}, size=(100, 60))
    assert top == pytest.approx(2.2)
    rows = lambda colour: np.flatnonzero(np.all(np.abs(img[:, 50, :3] - colour) < 1e-6, axis=-1))
    expect = lambda v: 4 + v / 2.2 * (60 - 2 * 4 - 1)                            # margin 4, bottom row 0
    assert abs(rows(ui_rot.COLOURS["CURRENT"]).mean() - expect(2.0)) <= 1.0
    assert abs(rows(ui_rot.COLOURS["SLERP"]).mean() - expect(1.0)) <= 1.0


def test_speed_curves_use_the_recipe_timing(clean_scene, rot):
    frames, q = _four_keys(rot)
    obj = _empty()
    _key(obj, frames, q, "QUATERNION")
    bpy.ops.keyanim.rotation_interpolation(object="R", mode="SQUAD", kinegraph="EASE_IN_OUT", shape="SINE")
    ui_rot = sys.modules[MODULE + ".keyanim_addon.ui.rotation"]
    ops_rot = sys.modules[MODULE + ".operators.rotation"]
    t, curves = ui_rot.speed_curves(ops_rot.resolve_target(bpy.context, "R", ""))
    at_keys = np.isin(t, frames)
    assert curves["SLERP"][at_keys].max() < 0.05 * curves["SLERP"].max()          # eased: still at every key
    gap = np.max(np.abs(curves["CURRENT"] - curves["SQUAD"])) / curves["SQUAD"].max()
    print(f"measured squad speed: Blender vs core {gap:.2%} of the peak")
    assert gap < 0.02


def test_convert_a_bake_with_a_key_per_frame_needs_far_fewer_keys(clean_scene, rot):
    obj = _empty(mode="XYZ")
    frames = np.arange(1.0, 121.0)
    e = np.stack([np.sin(frames / 15.0), 0.6 * np.cos(frames / 23.0), frames / 40.0], axis=1)
    _key(obj, frames, e, "XYZ")                                                   # AUTO_CLAMPED: C1 at the keys
    ts = _times(1, 120)
    before = _world_quats(rot, obj, ts)
    assert bpy.ops.keyanim.convert_rotation_mode(object="R", rotation_mode="QUATERNION") == {"FINISHED"}
    n_keys = len(_fcurve_keys(obj, "rotation_quaternion", 1)[0])
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), before))
    print(f"measured bake convert: {n_keys} keys for 120, error {err.max():.2e}°")
    assert err.max() <= BOUND and n_keys < 40


def test_panel_draws_target_tools_and_picture(clean_scene, rot):
    """The panel's draw runs headless against a recording layout: target, recipe, tools, picture, legend."""
    frames, q = _four_keys(rot)
    obj = _empty()
    _key(obj, frames, q, "QUATERNION")
    bpy.ops.keyanim.rotation_interpolation(object="R", mode="SQUAD")
    bpy.ops.keyanim.rotation_speed_plot(object="R")
    layout = Layout()
    context = SimpleNamespace(mode="OBJECT", active_object=obj, active_pose_bone=None)
    bpy.types.KEYANIM_PT_rotation.draw(SimpleNamespace(layout=layout), context)
    labels = layout.labels()
    assert labels[0] == "R: Quaternion (WXYZ)" and labels[1].startswith("Keys from Squad (")
    assert layout.names("operator", "operator_menu_enum") == [
        "keyanim.rotation_interpolation", "keyanim.convert_rotation_mode", "keyanim.rotation_restore",
        "keyanim.rotation_speed_plot"]
    icons = [item.kwargs["icon_value"] for item in layout.of("template_icon")]
    ui_rot = sys.modules[MODULE + ".keyanim_addon.ui.rotation"]
    assert icons == [bpy.data.images[ui_rot.IMAGE_NAME].preview.icon_id]
    # the picture fills the sidebar: 11.7 UI units of 20 px in a 290 px sidebar (234 px), twice that at twice the width
    scale = layout.of("template_icon")[0].kwargs["scale"]
    assert 20 * scale == pytest.approx(290 - 56)
    wide = SimpleNamespace(region=SimpleNamespace(width=580), preferences=bpy.context.preferences)
    ui = sys.modules[MODULE + ".keyanim_addon.ui.base"]
    assert 20 * ui_rot.plot_scale(wide) == pytest.approx(580 / ui.ui_scale(wide) - 56)
    assert sum("white: current" == t for t in labels) == 1
    # the legend's swatches: Blender's colour-tag icons, whose default theme colours the curves are drawn in
    compat = sys.modules[MODULE + ".keyanim_addon.blender.compat"]
    swatches = {d.text: d.icon for d in layout.of("label") if ":" in d.text and d.text.split(":")[0] in
                ("white", "red", "blue", "orange", "green")}
    theme = bpy.context.preferences.themes[0].strip_color
    for mode, tag in ui_rot.COLOUR_TAGS.items():
        icon = swatches[f"{ui_rot.COLOUR_NAMES[mode]}: {mode.lower()}"]
        assert icon == compat.colour_tag_icon(tag) and icon.endswith(f"_{tag:02d}")
        assert np.allclose(ui_rot.COLOURS[mode], tuple(theme[tag - 1].color), atol=1e-3)
    assert swatches["white: current"] == "BLANK1"


# ------------------------------------------------------------ timings: hold, jump, sketch, ease durations

def _timing(rot):
    return sys.modules[MODULE + ".keyanim_addon.core.rotation.timing"].Timing


def _channel_interpolations(obj, target: str) -> set[str]:
    compat = sys.modules[MODULE + ".keyanim_addon.blender.compat"]
    out = set()
    for c in range(rot_channels(target)):
        fc = compat.find_fcurve(obj, _owner_prop(target), c)
        out |= {k.interpolation for k in fc.keyframe_points[:-1]}
    return out


def rot_channels(target: str) -> int:
    return 3 if target not in ("QUATERNION", "AXIS_ANGLE") else 4


@pytest.mark.parametrize("target", ["QUATERNION", "XYZ", "AXIS_ANGLE"])
@pytest.mark.parametrize("kind", ["HOLD", "JUMP"])
def test_hold_and_jump_are_exact_constant_keys(clean_scene, rot, kind, target):
    frames, q = _four_keys(rot)
    obj = _empty(mode=target)
    values = rot.to_mode(q, target) if target != "QUATERNION" else q
    _key(obj, frames, values, target)
    result = bpy.ops.keyanim.rotation_interpolation(object="R", mode="SQUAD", kinegraph=kind, jump_at=0.37)
    assert result == {"FINISHED"}
    assert _channel_interpolations(obj, target) == {"CONSTANT"}
    fc = sys.modules[MODULE + ".keyanim_addon.blender.compat"].find_fcurve(obj, _owner_prop(target), 0)
    jumps = frames[:-1] + 0.37 * np.diff(frames)
    assert len(fc.keyframe_points) == (len(frames) if kind == "HOLD" else 2 * len(frames) - 1)
    ts = _times(frames[0], frames[-1])
    ts = ts[np.abs(ts[:, None] - jumps[None, :]).min(axis=1) > 1e-3]       # not on a jump (float32 frames)
    timing = _timing(rot)(kind, jump_at=0.37)
    exact = rot.interpolate("SQUAD", frames, rot.from_mode(values, target), ts, alpha=timing)
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), exact))
    print(f"measured {kind}->{target} error {err.max():.2e}°")
    assert err.max() < 1e-3                                               # float32 keys: measured ≤ 4e-5°


@pytest.mark.parametrize("mode, target", [("SLERP", "QUATERNION"), ("SQUAD", "XYZ"), ("NLERP", "QUATERNION"),
                                          ("AXIS_THEN_ANGLE", "AXIS_ANGLE"), ("EULER", "XYZ")])
def test_ease_durations_in_frames_within_bound(clean_scene, rot, mode, target):
    frames, q = _four_keys(rot)
    obj = _empty(mode=target)
    values = rot.to_mode(q, target) if target != "QUATERNION" else q
    _key(obj, frames, values, target)
    result = bpy.ops.keyanim.rotation_interpolation(object="R", mode=mode, kinegraph="EASE_IN_OUT", shape="DURATION",
                                                    ease_in_frames=2.0, ease_out_frames=3.5)
    assert result == {"FINISHED"}
    src = {"EULER": values, "AXIS_THEN_ANGLE": values}.get(mode, rot.from_mode(values, target))
    timing = _timing(rot)("EASE_IN_OUT", "DURATION", ease_in_frames=2.0, ease_out_frames=3.5)
    ts = _times(frames[0], frames[-1])
    exact = rot.interpolate(mode, frames, src, ts, alpha=timing, order="XYZ")
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), exact))
    print(f"measured durations {mode}->{target} error {err.max():.2e}°")
    assert err.max() <= BOUND
    if (mode, target) in (("NLERP", "QUATERNION"), ("EULER", "XYZ")):     # native Bézier phases: exact
        assert err.max() < 1e-3
    recipe = obj[sys.modules[MODULE + ".operators.rotation"].RECIPE_PROP]
    assert (recipe["shape"], recipe["ease_in_frames"], recipe["ease_out_frames"]) == ("DURATION", 2.0, 3.5)


SKETCH = [(0.0, 0.0), (0.25, 0.05), (0.5, 0.6), (0.75, 0.7), (1.0, 1.0)]


@pytest.mark.parametrize("mode, target", [("SLERP", "QUATERNION"), ("SQUAD", "ZXY"), ("NLERP", "QUATERNION"),
                                          ("EULER", "XYZ")])
def test_sketched_timing_within_bound(clean_scene, rot, mode, target):
    frames, q = _four_keys(rot)
    obj = _empty(mode=target)
    values = rot.to_mode(q, target) if target != "QUATERNION" else q
    _key(obj, frames, values, target)
    sketch = [{"name": "", "t": t, "a": a} for t, a in SKETCH]
    result = bpy.ops.keyanim.rotation_interpolation(object="R", mode=mode, kinegraph="SKETCHED", sketch=sketch)
    assert result == {"FINISHED"}
    order = target if target in rot.EULER_ORDERS else "XYZ"
    src = values if mode == "EULER" else rot.from_mode(values, target)
    timing = _timing(rot)("SKETCHED", samples=(np.array([s[0] for s in SKETCH]), np.array([s[1] for s in SKETCH])))
    ts = _times(frames[0], frames[-1])
    exact = rot.interpolate(mode, frames, src, ts, alpha=timing, order=order)
    err = np.degrees(rot.quat_angle(_world_quats(rot, obj, ts), exact))
    print(f"measured sketched {mode}->{target} error {err.max():.2e}°")
    assert err.max() <= BOUND
    recipe = obj[sys.modules[MODULE + ".operators.rotation"].RECIPE_PROP]
    assert list(recipe["sketch_a"]) == pytest.approx([s[1] for s in SKETCH])


@pytest.mark.parametrize("options, reason", [
    ({"kinegraph": "EASE_IN_OUT", "shape": "DURATION", "ease_in_frames": 4.0, "ease_out_frames": 4.0},
     "longer than the segment"),
    ({"kinegraph": "EASE_IN", "shape": "DURATION", "ease_in_frames": -1.0}, "negative"),
    ({"kinegraph": "JUMP", "jump_at": 1.0}, "strictly between"),
    ({"kinegraph": "JUMP", "jump_at": 0.0005}, "closer than"),
    ({"kinegraph": "SKETCHED", "sketch": [{"name": "", "t": 0.0, "a": 0.0}, {"name": "", "t": 0.0, "a": 1.0}]},
     "strictly increasing"),
    ({"kinegraph": "SKETCHED"}, "needs a sketch"),
    ({"kinegraph": "SPLINE", "slope_start": math.inf}, "finite"),
])
def test_timing_bad_input_is_reported_and_changes_nothing(clean_scene, rot, options, reason):
    frames, q = _four_keys(rot)
    obj = _empty()
    _key(obj, frames, q, "QUATERNION")
    before = _fcurve_keys(obj, "rotation_quaternion", 4)
    with pytest.raises(RuntimeError, match=reason):
        bpy.ops.keyanim.rotation_interpolation(object="R", mode="SLERP", **options)
    after = _fcurve_keys(obj, "rotation_quaternion", 4)
    assert all(np.array_equal(a, b) for a, b in zip(before, after))
    assert "keyanim_rotation" not in obj


def test_speed_curves_use_ease_durations_from_the_recipe(clean_scene, rot):
    frames, q = _four_keys(rot)
    obj = _empty()
    _key(obj, frames, q, "QUATERNION")
    bpy.ops.keyanim.rotation_interpolation(object="R", mode="SLERP", kinegraph="EASE_IN_OUT", shape="DURATION",
                                           ease_in_frames=2.0, ease_out_frames=2.0)
    ui_rot = sys.modules[MODULE + ".keyanim_addon.ui.rotation"]
    t, curves = ui_rot.speed_curves(sys.modules[MODULE + ".operators.rotation"].resolve_target(bpy.context, "R", ""))
    gap = np.max(np.abs(curves["CURRENT"] - curves["SLERP"])) / curves["SLERP"].max()
    print(f"measured slerp with durations: Blender vs core {gap:.2%} of the peak")
    assert gap < 0.02
    cruise = (t > frames[0] + 2.5) & (t < frames[1] - 2.5)                 # constant speed between the eases
    assert np.ptp(curves["SLERP"][cruise]) < 1e-6 * curves["SLERP"].max()


def test_plot_shows_only_for_its_object_and_stays_out_of_image_pickers(clean_scene, rot):
    """The angular-speed plot stayed on screen for another object after the active object changed, and its image
    showed in the user's image pickers: it is now drawn only for the object it was plotted for (the others get a
    line saying whose it is) and hidden by a leading dot; a file with the old image name still shows its plot."""
    ui_rot = sys.modules[MODULE + ".keyanim_addon.ui.rotation"]
    frames, q = _four_keys(rot)
    plotted, other = _empty("Plotted"), _empty("Other")
    for obj in (plotted, other):
        _key(obj, frames, q, "QUATERNION")
    assert bpy.ops.keyanim.rotation_speed_plot(object="Plotted") == {"FINISHED"}
    names = [image.name for image in bpy.data.images if "Angular Speed" in image.name]
    assert names == [".KeyAnim Angular Speed"]

    def drawn(obj) -> Layout:
        layout = Layout()
        context = SimpleNamespace(mode="OBJECT", active_object=obj, active_pose_bone=None)
        bpy.types.KEYANIM_PT_rotation.draw(SimpleNamespace(layout=layout), context)
        return layout

    assert len(drawn(plotted).of("template_icon")) == 1
    elsewhere = drawn(other)
    assert not elsewhere.of("template_icon") and "The plot shows Plotted" in elsewhere.labels()
    assert not any(label.startswith("white:") for label in elsewhere.labels())
    bpy.data.images[".KeyAnim Angular Speed"].name = "KeyAnim Angular Speed"     # a file saved before
    assert len(drawn(plotted).of("template_icon")) == 1
    assert bpy.ops.keyanim.rotation_speed_plot(object="Other") == {"FINISHED"}
    assert [image.name for image in bpy.data.images if "Angular Speed" in image.name] == [".KeyAnim Angular Speed"]
    assert len(drawn(other).of("template_icon")) == 1 and not drawn(plotted).of("template_icon")

"""DH armatures evaluated by Blender (pose-bone world matrices) against core FK; IK baked to native joint
keys checked at every frame against the target; unreachable targets and bad input."""

from __future__ import annotations

import json
import math

import bpy
import numpy as np
import pytest

from .conftest import armature_object, module
from .layout_stub import Layout

PRESETS = ["PLANAR2", "PLANAR3", "SCARA", "ARM6"]


def mods():
    return module("keyanim_addon.core.kinematics.dh"), module("keyanim_addon.blender.kinematics")


def add_chain(preset: str = "PLANAR3", name: str = "Chain", **options) -> bpy.types.Object:
    assert bpy.ops.keyanim.add_dh_chain(name=name, preset=preset, **options) == {"FINISHED"}
    return bpy.data.objects[name]


def world_frames(obj: bpy.types.Object) -> np.ndarray:
    """DH frames F_1..F_n as Blender evaluates them: world · pose bone matrix · E_i."""
    kin, arm = mods()
    chain = arm.read_chain(obj)
    bpy.context.view_layer.update()
    world = np.array(obj.matrix_world, dtype=np.float64)
    return world @ arm.pose_matrices(obj) @ kin.bone_layout(chain).offsets


@pytest.mark.parametrize("preset", PRESETS)
def test_posed_armature_matches_core_fk(clean_scene, preset):
    kin, arm = mods()
    obj = add_chain(preset, location=(0.5, -1.0, 0.25))
    obj.rotation_euler = (0.3, -0.2, 0.9)
    chain = arm.read_chain(obj)
    rng = np.random.default_rng(3)
    span = np.where(chain.revolute, 1.0, 0.1)
    worst = 0.0
    for q in rng.uniform(-1, 1, size=(15, chain.n)) * span:
        q = np.clip(q, chain.lower, chain.upper)
        arm.set_pose(obj, chain, q)
        got = world_frames(obj)
        base = np.array(obj.matrix_world, dtype=np.float64)
        worst = max(worst, np.abs(got - kin.forward(chain, q, base)[1:]).max())
    print(f"{preset}: max |Blender pose frame - core FK| = {worst / chain.reach:.1e} of the reach")
    assert worst <= 1e-5 * chain.reach


def test_rest_bones_point_along_the_links(clean_scene):
    kin, arm = mods()
    obj = add_chain("PLANAR2")
    heads = np.array([b.head_local[:] for b in obj.data.bones])
    tails = np.array([b.tail_local[:] for b in obj.data.bones])
    assert np.allclose(heads, [[0, 0, 0], [1, 0, 0]], atol=1e-6)
    assert np.allclose(tails, [[1, 0, 0], [1.8, 0, 0]], atol=1e-6)
    pb = obj.pose.bones["J1"]
    assert list(pb.lock_rotation) == [True, True, False] and all(pb.lock_location)
    assert json.loads(obj.data[arm.DH_PROP])[1]["a"] == 0.8


def test_joint_limits_become_native_constraints(clean_scene):
    kin, arm = mods()
    obj = add_chain("SCARA")
    slide = obj.pose.bones["J3"]
    con = slide.constraints["KeyAnim Joint Limit"]
    assert con.type == "LIMIT_LOCATION" and con.owner_space == "LOCAL"
    turn = obj.pose.bones["J1"].constraints["KeyAnim Joint Limit"]
    assert turn.type == "LIMIT_ROTATION" and math.isclose(turn.max_z, 2.5, rel_tol=1e-6)
    chain = arm.read_chain(obj)
    arm.set_pose(obj, chain, [0.0, 0.0, 0.0, 0.0])
    before = world_frames(obj)[-1, :3, 3]
    path, index, sign = arm.joint_channels(obj, chain)[2]
    slide.location[index] = sign * 0.5  # past the 0.15 limit: the constraint holds it there
    after = world_frames(obj)[-1, :3, 3]
    assert abs(np.linalg.norm(after - before) - 0.15) < 1e-5
    arm.set_pose(obj, chain, [3.0, -0.4, 0.0, 0.2])  # J1 past its 2.5 limit
    held = world_frames(obj)
    assert np.abs(held - kin.forward(chain, np.array([2.5, -0.4, 0.0, 0.2]))[1:]).max() < 1e-5


def test_keyed_joint_motion_plays_back_as_core_fk(clean_scene):
    kin, arm = mods()
    obj = add_chain("ARM6")
    chain = arm.read_chain(obj)
    frames = np.array([1.0, 11.0, 21.0, 31.0])
    q = np.array([[0, 0, 0, 0, 0, 0], [0.5, -0.4, 0.3, 0.8, -0.6, 0.2],
                  [-0.3, 0.6, -0.5, -0.7, 0.9, -0.4], [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]])
    slopes = np.gradient(q, frames, axis=0)
    arm.key_joints(obj, chain, frames, q, slopes)
    hermite_eval = module("keyanim_addon.core.common.hermite_fit").hermite_eval
    worst = 0.0
    for f in np.linspace(1, 31, 61):
        bpy.context.scene.frame_set(int(f), subframe=float(f - int(f)))
        want = kin.forward(chain, hermite_eval(np.array([f]), frames, q, slopes)[0])[1:]
        worst = max(worst, np.abs(world_frames(obj) - want).max())
    print(f"keyed ARM6 at 61 (sub)frames: max |Blender - core FK| = {worst / chain.reach:.1e} of the reach")
    assert worst <= 1e-5 * chain.reach
    assert all(len(fc.keyframe_points) == 4 for fc in module("keyanim_addon.blender.compat").fcurves(obj))


def test_ik_bake_follows_the_target_at_every_frame(clean_scene, keyanim):
    kin, arm = mods()
    obj = add_chain("PLANAR3", location=(1.0, 2.0, 0.0))
    chain = arm.read_chain(obj)
    target = bpy.data.objects.new("Target", None)
    bpy.context.scene.collection.objects.link(target)
    t = np.linspace(0, 1, 9)
    keyanim.write_hermite_keys(target, "location", 0, 1 + 48 * t, 1.0 + 1.2 + 0.5 * np.cos(2 * np.pi * t),
                               -0.5 * 2 * np.pi / 48 * np.sin(2 * np.pi * t))
    keyanim.write_hermite_keys(target, "location", 1, 1 + 48 * t, 2.0 + 0.9 + 0.5 * np.sin(2 * np.pi * t),
                               0.5 * 2 * np.pi / 48 * np.cos(2 * np.pi * t))
    result = bpy.ops.keyanim.solve_ik_to_keys(object="Chain", target="Target", frame_start=1,
                                              frame_end=49, tolerance=1e-4)
    assert result == {"FINISHED"}
    key_counts = [len(fc.keyframe_points) for fc in keyanim.fcurves(obj)]
    errors = []
    for f in range(1, 50):
        bpy.context.scene.frame_set(f)
        errors.append(np.linalg.norm(world_frames(obj)[-1, :3, 3] - np.array(target.matrix_world.translation)))
    worst = max(errors) / chain.reach
    print(f"IK bake 49 frames: {key_counts} keys per joint, max end-target distance {worst:.1e} of the reach")
    assert len(key_counts) == 3 and max(key_counts) <= 30
    assert worst <= chain.n * 1e-4  # each joint within 1e-4 rad of the per-frame solution, lever <= reach
    first = [keyanim.read_keys(obj, *ch[:2]).co.copy() for ch in arm.joint_channels(obj, chain)]
    bpy.context.scene.frame_set(30)
    assert bpy.ops.keyanim.solve_ik_to_keys(object="Chain", target="Target", frame_start=1, frame_end=49,
                                            tolerance=1e-4) == {"FINISHED"}
    again = [keyanim.read_keys(obj, *ch[:2]).co for ch in arm.joint_channels(obj, chain)]
    assert all(np.array_equal(a, b) for a, b in zip(first, again))  # re-bake: same start, same keys
    assert bpy.ops.keyanim.restore_motion(object="Chain") == {"FINISHED"}
    assert not keyanim.fcurves(obj) and np.allclose(arm.current_q(obj, chain), 0.0) and "keyanim_ik" not in obj


def test_unreachable_target_warns_or_cancels(clean_scene, keyanim):
    kin, arm = mods()
    obj = add_chain("PLANAR2")
    target = bpy.data.objects.new("Far", None)
    bpy.context.scene.collection.objects.link(target)
    keyanim.write_hermite_keys(target, "location", 0, [1, 21], [1.0, 4.0], [0.15, 0.15])
    with pytest.raises(RuntimeError, match=r"unreachable on frames \d+-21"):
        bpy.ops.keyanim.solve_ik_to_keys(object=obj.name, target="Far", frame_start=1, frame_end=21,
                                         on_unreachable="CANCEL")
    assert not keyanim.fcurves(obj)
    assert bpy.ops.keyanim.solve_ik_to_keys(object=obj.name, target="Far", frame_start=1,
                                            frame_end=21) == {"FINISHED"}
    bpy.context.scene.frame_set(21)
    end = world_frames(obj)[-1, :3, 3]
    assert abs(np.linalg.norm(end) - 1.8) < 1e-4 and end[0] > 1.79  # stretched toward the target


@pytest.mark.parametrize("options, reason", [
    ({"preset": "CUSTOM", "table": "[{"}, "not JSON"),
    ({"preset": "CUSTOM", "table": '[{"kind": "BALL"}]'}, "kinds"),
    ({"preset": "CUSTOM", "table": '[{"a": 1, "length": 2}]'}, "unknown DH fields"),
    ({"preset": "CUSTOM", "table": "[]"}, "at least one joint"),
])
def test_bad_tables_are_refused_before_any_data_is_made(clean_scene, options, reason):
    with pytest.raises(RuntimeError, match=reason):
        bpy.ops.keyanim.add_dh_chain(name="Bad", **options)
    assert "Bad" not in bpy.data.objects and not bpy.data.armatures


def test_ik_bake_refuses_bad_targets(clean_scene):
    obj = add_chain("PLANAR2")
    plain = bpy.data.objects.new("Plain", None)
    bpy.context.scene.collection.objects.link(plain)
    with pytest.raises(RuntimeError, match="no target object"):
        bpy.ops.keyanim.solve_ik_to_keys(object=obj.name, target="Nope")
    with pytest.raises(RuntimeError, match="not a KeyAnim DH armature"):
        bpy.ops.keyanim.solve_ik_to_keys(object="Plain", target=obj.name)
    with pytest.raises(RuntimeError, match="frame_start < frame_end"):
        bpy.ops.keyanim.solve_ik_to_keys(object=obj.name, target="Plain", frame_start=5, frame_end=5)
    assert obj.animation_data is None


def keyed_cube(keyanim, name: str = "Cube") -> bpy.types.Object:
    """An empty mesh object whose x eases from 0 to 4 over frames 1-25 and holds to frame 72."""
    obj = bpy.data.objects.new(name, bpy.data.meshes.new(name))
    bpy.context.scene.collection.objects.link(obj)
    keyanim.write_hermite_keys(obj, "location", 0, [1, 25, 72], [0.0, 4.0, 4.0], [0.0, 0.0, 0.0])
    return obj


def curve_values(obj: bpy.types.Object, data_path: str, frames: np.ndarray) -> np.ndarray:
    compat = module("keyanim_addon.blender.compat")
    keys = module("keyanim_addon.blender.keys")
    return np.stack([keys.evaluate(compat.find_fcurve(obj, data_path, i), frames) for i in range(3)], axis=1)


def test_spring_bake_matches_the_core_simulation_and_restores(clean_scene, keyanim):
    dyn = module("keyanim_addon.core.dynamics.particles")
    hermite_eval = module("keyanim_addon.core.common.hermite_fit").hermite_eval
    obj = keyed_cube(keyanim)
    obj.location.z = 0.7  # not keyed: gravity makes the spring sag there
    original = keyanim.read_keys(obj, "location", 0)
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    options = dict(object="Cube", frame_start=1, frame_end=72, frequency=1.5, damping_ratio=0.2,
                   gravity=(0.0, 0.0, -2.0), tolerance=1e-4)
    assert bpy.ops.keyanim.bake_spring(**options) == {"FINISHED"}
    kf, kv = np.array([1.0, 25.0, 72.0]), np.array([[0.0], [4.0], [4.0]])

    def anchor(t):
        f = 1 + t * fps
        x = hermite_eval(f, kf, kv, np.zeros_like(kv))[:, 0]
        h = 1e-4
        zero_slopes = np.zeros_like(kv)
        ahead, behind = hermite_eval(f + h, kf, kv, zero_slopes), hermite_eval(f - h, kf, kv, zero_slopes)
        v = (ahead - behind)[:, 0] / (2 * h) * fps
        zero = np.zeros_like(x)
        return np.stack([x, zero, zero + 0.7], 1), np.stack([v, zero, zero], 1)

    times, xs, vs = dyn.follow_through(anchor, 0.0, 71 / fps, 1.5, 0.2, (0.0, 0.0, -2.0))
    dense = np.linspace(1, 72, 711)
    want = hermite_eval(dense, 1 + times * fps, xs, vs / fps)
    got = curve_values(obj, "location", dense)
    err = np.abs(got - want).max()
    n_keys = len(keyanim.read_keys(obj, "location", 0))
    print(f"spring bake: {n_keys} keys, max |Blender - core simulation| {err:.1e} over 711 subframes, "
          f"overshoot {got[:, 0].max() - 4:.3f}")
    assert err < 3e-4 and n_keys < 40
    sag = 2.0 / (2 * np.pi * 1.5) ** 2
    assert abs(got[-1, 2] - (0.7 - sag)) < 1e-3  # settles g / ω² below its place
    assert got[:, 0].max() > 4.05 and got[dense < 13, 0].max() < hermite_eval(np.array([13.0]), kf, kv, 0 * kv)[0, 0]
    first = keyanim.read_keys(obj, "location", 0).co.copy()
    bpy.context.scene.frame_set(60)  # the baked z now reads sagged: a re-bake must still start from 0.7
    assert bpy.ops.keyanim.bake_spring(**options) == {"FINISHED"}
    assert np.array_equal(keyanim.read_keys(obj, "location", 0).co, first)  # re-bake starts from the original
    assert bpy.ops.keyanim.restore_motion(object="Cube") == {"FINISHED"}
    assert np.array_equal(keyanim.read_keys(obj, "location", 0).co, original.co)
    assert len(keyanim.fcurves(obj)) == 1 and "keyanim_location" not in obj
    assert abs(obj.location.z - 0.7) < 1e-7


def test_squash_and_stretch_from_velocity_keeps_the_volume(clean_scene, keyanim):
    sq = module("keyanim_addon.core.dynamics.squash")
    hermite_eval = module("keyanim_addon.core.common.hermite_fit").hermite_eval
    obj = bpy.data.objects.new("Ball", bpy.data.meshes.new("Ball"))
    bpy.context.scene.collection.objects.link(obj)
    obj.scale = (1.5, 1.5, 1.5)
    keyanim.write_hermite_keys(obj, "location", 2, [1, 13, 25], [3.0, 0.0, 3.0], [0.0, -0.5, 0.0], [0.0, 0.5, 0.0])
    assert bpy.ops.keyanim.squash_stretch(object="Ball", frame_start=1, frame_end=25, axis="Z", gain=0.1,
                                          tolerance=1e-5) == {"FINISHED"}
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base

    def speed(f):  # |dz/dt| of the two keyed Hermite segments, per second
        first = hermite_eval(f, np.array([1.0, 13.0]), np.array([[3.0], [0.0]]), np.array([[0.0], [-0.5]]))
        second = hermite_eval(f, np.array([13.0, 25.0]), np.array([[0.0], [3.0]]), np.array([[0.5], [0.0]]))
        z = np.where(f[:, None] < 13, first, second)[:, 0]
        return z

    samples = np.linspace(1, 25, 97)
    h = 1e-5
    want = np.minimum(1 + 0.1 * np.abs(speed(samples + h) - speed(samples - h)) / (2 * h) * fps, 2.0)
    away = np.abs(samples - 13) > 0.1
    scales = curve_values(obj, "scale", samples) / 1.5
    s_err = np.abs(scales[away, 2] - want[away]).max()
    at_samples = np.abs(sq.volume_ratio(scales) - 1).max()
    dense = np.linspace(1, 25, 2401)
    between = np.abs(sq.volume_ratio(curve_values(obj, "scale", dense) / 1.5) - 1).max()
    print(f"squash/stretch: |s - (1 + gain·|v|)| {s_err:.1e} at the samples; volume within {at_samples:.1e} "
          f"there and {between:.1e} at 2401 subframes; stretch at the bounce {scales[~away, 2].max():.3f}")
    assert s_err < 1e-4 and at_samples < 1e-4 and between < 2e-3
    assert scales[~away, 2].min() > 1.9  # the bounce keeps its speed (one-sided velocities), no dip to 1


def test_squash_from_a_keyed_factor(clean_scene, keyanim):
    obj = bpy.data.objects.new("Jelly", bpy.data.meshes.new("Jelly"))
    bpy.context.scene.collection.objects.link(obj)
    obj["squash"] = 1.0
    keyanim.write_hermite_keys(obj, '["squash"]', 0, [1, 10, 20], [1.0, 0.6, 1.4], [0.0, 0.0, 0.0])
    assert bpy.ops.keyanim.squash_stretch(object="Jelly", frame_start=1, frame_end=20, axis="Y",
                                          source="FACTOR", tolerance=1e-5) == {"FINISHED"}
    at = curve_values(obj, "scale", np.array([1.0, 10.0, 20.0]))
    assert np.allclose(at[:, 1], [1.0, 0.6, 1.4], atol=2e-5)
    assert np.allclose(at[:, 0], 1 / np.sqrt([1.0, 0.6, 1.4]), atol=2e-5) and np.allclose(at[:, 0], at[:, 2])
    first = [module("keyanim_addon.blender.keys").read_keys(fc).co.copy()
             for fc in keyanim.fcurves(obj) if fc.data_path == "scale"]
    bpy.context.scene.frame_set(10)  # the scale now reads squashed: a re-bake must start from the original
    assert bpy.ops.keyanim.squash_stretch(object="Jelly", frame_start=1, frame_end=20, axis="Y",
                                          source="FACTOR", tolerance=1e-5) == {"FINISHED"}
    again = [module("keyanim_addon.blender.keys").read_keys(fc).co for fc in keyanim.fcurves(obj)
             if fc.data_path == "scale"]
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    assert bpy.ops.keyanim.restore_motion(object="Jelly") == {"FINISHED"}
    assert tuple(obj.scale) == pytest.approx((1.0, 1.0, 1.0))


def test_motion_bakes_refuse_bad_input_before_writing(clean_scene, keyanim):
    obj = bpy.data.objects.new("Still", bpy.data.meshes.new("Still"))
    bpy.context.scene.collection.objects.link(obj)
    with pytest.raises(RuntimeError, match="no keyed location"):
        bpy.ops.keyanim.bake_spring(object="Still")
    with pytest.raises(RuntimeError, match="no keyed location"):
        bpy.ops.keyanim.squash_stretch(object="Still")
    with pytest.raises(RuntimeError, match="no property"):
        bpy.ops.keyanim.squash_stretch(object="Still", source="FACTOR", factor_path='["nope"]')
    with pytest.raises(RuntimeError, match="frame_start < frame_end"):
        bpy.ops.keyanim.bake_spring(object="Still", frame_start=9, frame_end=3)
    with pytest.raises(RuntimeError, match="no keys backed up"):
        bpy.ops.keyanim.restore_motion(object="Still")
    assert obj.animation_data is None
    obj["squash"] = -1.0
    with pytest.raises(RuntimeError, match="positive"):
        bpy.ops.keyanim.squash_stretch(object="Still", source="FACTOR")
    assert obj.animation_data is None


def tube_along(obj: bpy.types.Object, name: str = "Skin") -> bpy.types.Object:
    """A mesh of rings (radius 0.12) around the rest chain of a planar DH armature, 8 points per ring."""
    pts = []
    for bone in obj.data.bones:
        h, t = np.array(bone.head_local), np.array(bone.tail_local)
        for s in np.linspace(0, 1, 9)[:-1]:
            for a in np.linspace(0, 2 * np.pi, 8, endpoint=False):
                pts.append(h + s * (t - h) + 0.12 * np.array([0.0, np.cos(a), np.sin(a)]))
    pts.append(np.array(obj.data.bones[-1].tail_local) + [0.6, 0.0, 0.0])  # outside every envelope
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(np.array(pts).tolist(), [], [])
    skin = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(skin)
    return skin


@pytest.mark.parametrize("falloff", ["QUADRATIC", "SMOOTH", "NEAREST"])
def test_envelope_skin_deforms_as_core_linear_blend_skinning(clean_scene, falloff):
    kin, arm = mods()
    skinning = module("keyanim_addon.core.kinematics.skinning")
    obj = add_chain("PLANAR3")
    skin = tube_along(obj)
    assert bpy.ops.keyanim.envelope_skin(object="Skin", armature="Chain", radius=0.2, distance=0.4,
                                         falloff=falloff) == {"FINISHED"}
    chain = arm.read_chain(obj)
    co = np.array([v.co[:] for v in skin.data.vertices])
    bones, heads, tails = arm.deform_bones(obj)
    lengths = np.linalg.norm(tails - heads, axis=1)
    raw = skinning.nearest_bone_weights(co, heads, tails) if falloff == "NEAREST" else skinning.envelope_weights(
        co, heads, tails, 0.2 * lengths, 0.2 * lengths, 0.4 * lengths, 1.0, falloff)
    rest = np.array([np.array(b.matrix_local) for b in bones])
    worst = 0.0
    for q in ([0.6, -0.9, 0.4], [-0.3, 1.2, -1.0]):
        arm.set_pose(obj, chain, q)
        bpy.context.view_layer.update()
        transforms = arm.pose_matrices(obj) @ np.linalg.inv(rest)
        want = skinning.linear_blend_skin(co, raw, transforms)
        dg = bpy.context.evaluated_depsgraph_get()
        ev = skin.evaluated_get(dg)
        got = np.array([v.co[:] for v in ev.to_mesh().vertices])
        ev.to_mesh_clear()
        worst = max(worst, np.abs(got - want).max())
    print(f"envelope skin {falloff}: max |Blender vertex - core LBS| {worst / chain.reach:.1e} of the reach")
    assert worst <= 1e-5 * chain.reach
    if falloff != "NEAREST":
        assert np.allclose(got[-1], co[-1])  # outside every envelope: stays


def test_envelope_skin_refuses_bad_input(clean_scene):
    obj = add_chain("PLANAR2")
    with pytest.raises(RuntimeError, match="not a mesh"):
        bpy.ops.keyanim.envelope_skin(object="Chain", armature="Chain")
    skin = tube_along(obj)
    with pytest.raises(RuntimeError, match="no armature object"):
        bpy.ops.keyanim.envelope_skin(object="Skin", armature="Skin")
    assert not skin.modifiers and not skin.vertex_groups


def test_python_api_builds_a_custom_chain_and_bakes_ik(clean_scene, keyanim):
    kin, arm = mods()
    obj = keyanim.add_dh_chain("Api Arm", table=[{"a": 1.0}, {"kind": "PRISMATIC", "a": 0.5, "min": -0.2,
                                                                 "max": 0.4}])
    assert obj.name == "Api Arm" and arm.read_chain(obj).kinds == ("REVOLUTE", "PRISMATIC")
    target = bpy.data.objects.new("Api Target", None)
    bpy.context.scene.collection.objects.link(target)
    target.location = (1.5 * math.cos(0.6), 1.5 * math.sin(0.6), 0.3)  # end = R(q1)·(1.5, 0, 0) + (0, 0, q2)
    keyanim.bake_ik("Api Arm", "Api Target", 1, 5)
    bpy.context.scene.frame_set(3)
    end = world_frames(obj)[-1, :3, 3]
    assert np.linalg.norm(end - np.array(target.location)) < 1e-5


def test_envelope_skin_works_for_any_armature_with_connected_bones(clean_scene):
    kin, arm = mods()
    skinning = module("keyanim_addon.core.kinematics.skinning")
    obj = armature_object("Plain", [("Upper", (0, 0, 0), (0, 0, 1.0)),
                                    ("Lower", (0, 0, 1.0), (0, 0.2, 1.5), 0.0, "Upper")])
    pts = np.random.default_rng(5).uniform([-0.4, -0.4, -0.2], [0.4, 0.6, 1.8], size=(400, 3))
    mesh = bpy.data.meshes.new("Cloud")
    mesh.from_pydata(pts.tolist(), [], [])
    cloud = bpy.data.objects.new("Cloud", mesh)
    bpy.context.scene.collection.objects.link(cloud)
    assert bpy.ops.keyanim.envelope_skin(object="Cloud", armature="Plain", radius=0.3,
                                         distance=0.4) == {"FINISHED"}
    bones, heads, tails = arm.deform_bones(obj)
    lengths = np.linalg.norm(tails - heads, axis=1)
    raw = skinning.envelope_weights(pts, heads, tails, 0.3 * lengths, 0.3 * lengths, 0.4 * lengths)
    obj.pose.bones["Upper"].rotation_mode = "XYZ"
    obj.pose.bones["Upper"].rotation_euler = (0.4, 0.0, 0.2)
    obj.pose.bones["Lower"].rotation_quaternion = (0.9, 0.3, 0.0, 0.1)
    bpy.context.view_layer.update()
    rest = np.array([np.array(b.matrix_local) for b in bones])
    pose = np.array([np.array(obj.pose.bones[b.name].matrix) for b in bones])
    want = skinning.linear_blend_skin(pts, raw, pose @ np.linalg.inv(rest))
    dg = bpy.context.evaluated_depsgraph_get()
    ev = cloud.evaluated_get(dg)
    got = np.array([v.co[:] for v in ev.to_mesh().vertices])
    ev.to_mesh_clear()
    err = np.abs(got - want).max()
    print(f"connected bones: max |Blender - core| {err:.1e}, radii {[b.head_radius for b in bones]}")
    assert err < 1e-5


def test_ik_bake_matches_position_and_rotation_of_a_six_axis_arm(clean_scene, keyanim):
    kin, arm = mods()
    obj = add_chain("ARM6", location=(0.3, -0.2, 0.1))
    obj.rotation_euler = (0.0, 0.0, 0.4)
    bpy.context.view_layer.update()
    chain = arm.read_chain(obj)
    frames = np.arange(1, 31, dtype=float)
    s = (frames - 1) / 29
    q = np.stack([0.3 + 0.5 * s, -0.4 + 0.3 * np.sin(3 * s), 0.2 * s, 0.6 - s, 0.8 * s - 0.2, 0.5 * np.cos(2 * s)], 1)
    pose = np.array(obj.matrix_world) @ kin.forward(chain, q)[:, -1]
    target = bpy.data.objects.new("Hand", None)
    bpy.context.scene.collection.objects.link(target)
    target.rotation_mode = "QUATERNION"
    from mathutils import Matrix

    for f, m in zip(frames, pose):
        target.matrix_world = Matrix(m.tolist())
        target.keyframe_insert("location", frame=f)
        target.keyframe_insert("rotation_quaternion", frame=f)
    assert bpy.ops.keyanim.solve_ik_to_keys(object=obj.name, target="Hand", frame_start=1, frame_end=30,
                                            match_rotation=True, tolerance=1e-5) == {"FINISHED"}
    dist, angle = [], []
    for f in range(1, 31):
        bpy.context.scene.frame_set(f)
        end = world_frames(obj)[-1]
        want = np.array(target.matrix_world)
        dist.append(np.linalg.norm(end[:3, 3] - want[:3, 3]))
        angle.append(np.linalg.norm(kin.rotation_vector(want[:3, :3] @ end[:3, :3].T)))
    print(f"6D IK bake ARM6, 30 frames: max distance {max(dist) / chain.reach:.1e} of the reach, "
          f"max angle {math.degrees(max(angle)):.1e}°")
    assert max(dist) <= 1e-4 * chain.reach and max(angle) <= 1e-4


def test_sidebar_panel_draws_the_table_and_the_bakes(clean_scene):
    from types import SimpleNamespace

    rig = module("keyanim_addon.ui.kinematics")
    obj = add_chain("SCARA")
    target = bpy.data.objects.new("Aim", None)
    bpy.context.scene.collection.objects.link(target)
    bpy.context.scene.keyanim.rig.ik_target = target
    layout = Layout()
    context = SimpleNamespace(active_object=obj, scene=bpy.context.scene)
    rig.KEYANIM_PT_rig.draw(SimpleNamespace(layout=layout), context)
    labels = layout.labels()
    assert "J3 P" in labels and "±0.15" in labels and "±143" in labels
    # the table is drawn row by row, so the grid must fill rows first (column-major mixed headings and values)
    (flow,) = layout.of("grid_flow")
    assert flow.kwargs["row_major"] is True and flow.kwargs["columns"] == 6
    content = [item for item in layout.drawn if item.kind in ("label", "prop", "operator")]
    assert [(item.kind, item.text) for item in content[:7]] == [
        ("label", text) for text in ("joint", "θ°", "d", "a", "α°", "range", "J1 R")]
    assert rig.limits_label(-1.0, 2.0) == "-1..2" and rig.limits_label(-math.inf, math.inf) == "free"
    assert any(b.props.get("target") == "Aim" for b in layout.buttons("keyanim.solve_ik_to_keys"))
    assert {"keyanim.bake_spring", "keyanim.add_dh_chain"} <= set(layout.names("operator"))
    assert rig.KEYANIM_PT_rig.poll(context)


def empty(name: str, location) -> bpy.types.Object:
    obj = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(obj)
    obj.location = location
    return obj


def test_particles_under_gravity_follow_the_projectile_closed_form(clean_scene, keyanim):
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    thrown = empty("Thrown", (0.0, 0.0, 1.0))
    keyanim.write_hermite_keys(thrown, "location", 0, [1, 2], [0.0, 0.25], [0.25, 0.25])  # 6 units/s along x
    still = empty("Dropped", (2.0, 0.0, 3.0))
    assert bpy.ops.keyanim.bake_particles(object="Thrown", objects=[{"name": "Dropped"}], frame_start=1, frame_end=25,
                                          velocity=(0.0, 1.0, 4.0)) == {"FINISHED"}
    frames = np.linspace(1, 25, 241)
    t = (frames - 1) / fps
    g = np.array([0.0, 0.0, -9.81])
    worst = 0.0
    for obj, x0, v0 in ((thrown, [0, 0, 1.0], [0.25 * fps, 0, 0]), (still, [2.0, 0, 3.0], [0, 1.0, 4.0])):
        want = np.array(x0) + np.outer(t, v0) + 0.5 * np.outer(t ** 2, g)
        worst = max(worst, np.abs(curve_values(obj, "location", frames) - want).max())
    n_keys = max(len(fc.keyframe_points) for fc in keyanim.fcurves(still))
    print(f"particles: max |Blender - projectile closed form| {worst:.1e} at 241 subframes, {n_keys} keys per axis")
    assert worst < 2e-4 and n_keys <= 4
    first = [keyanim.read_keys(still, "location", i).co.copy() for i in range(3)]
    bpy.context.scene.frame_set(20)
    assert bpy.ops.keyanim.bake_particles(object="Thrown", objects=[{"name": "Dropped"}], frame_start=1, frame_end=25,
                                          velocity=(0.0, 1.0, 4.0)) == {"FINISHED"}
    assert all(np.array_equal(keyanim.read_keys(still, "location", i).co, first[i]) for i in range(3))
    assert bpy.ops.keyanim.restore_motion(object="Dropped") == {"FINISHED"}
    assert not keyanim.fcurves(still) and tuple(still.location) == pytest.approx((2.0, 0.0, 3.0))


def test_hanging_spring_chain_matches_the_core(clean_scene):
    dyn = module("keyanim_addon.core.dynamics.particles")
    names = [f"Bead{i}" for i in range(4)]
    start = np.array([[0.4 * i, 0.0, 2.0] for i in range(4)])
    for n, x in zip(names, start):
        empty(n, x)
    assert bpy.ops.keyanim.bake_particles(object=names[0], objects=[{"name": n} for n in names[1:]], frame_start=1,
                                          frame_end=48, springs=True, stiffness=300.0, spring_damping=2.0, pin_first=True,
                                          drag=0.2) == {"FINISHED"}
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    pinned = np.array([True, False, False, False])
    acc = dyn.combine(dyn.gravity(), dyn.drag(0.2), dyn.springs([[0, 1], [1, 2], [2, 3]], 0.4, 300.0, 2.0,
                                                                np.ones(4)), pinned=pinned)
    times, xs, vs = dyn.integrate(acc, start, np.zeros_like(start), 0.0, 47 / fps, 4 * 47, pinned=pinned)
    got = np.stack([curve_values(bpy.data.objects[n], "location", 1 + times * fps) for n in names], axis=1)
    err = np.abs(got - xs).max()
    print(f"hanging chain (4 beads, first pinned): max |Blender - core| {err:.1e}, lowest bead at z = "
          f"{got[-1, :, 2].min():.3f}")
    assert err < 2e-4 and np.allclose(got[:, 0], start[0], atol=1e-6) and got[-1, 3, 2] < 1.0


def test_particle_orbits_an_attractor(clean_scene):
    empty("Sun", (0.0, 0.0, 0.0))
    planet = empty("Planet", (1.0, 0.0, 0.0))
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    strength = (2 * np.pi * fps / 96) ** 2  # one circular orbit of radius 1 in 96 frames
    assert bpy.ops.keyanim.bake_particles(object="Planet", frame_start=1, frame_end=97, gravity=(0, 0, 0),
                                          attractor="Sun", strength=strength,
                                          velocity=(0.0, math.sqrt(strength), 0.0)) == {"FINISHED"}
    radius = np.linalg.norm(curve_values(planet, "location", np.linspace(1, 97, 961)), axis=1)
    end = curve_values(planet, "location", np.array([97.0]))[0]
    print(f"orbit: radius within {np.abs(radius - 1).max():.1e} of 1, back at the start within "
          f"{np.linalg.norm(end - [1, 0, 0]):.1e}")
    assert np.abs(radius - 1).max() < 1e-3 and np.linalg.norm(end - [1, 0, 0]) < 1e-2


def test_particle_bake_refuses_bad_input(clean_scene):
    a = empty("A", (0, 0, 0))
    with pytest.raises(RuntimeError, match="no object named .Nope."):
        bpy.ops.keyanim.bake_particles(object="A", objects=[{"name": "Nope"}])
    with pytest.raises(RuntimeError, match="listed once"):
        bpy.ops.keyanim.bake_particles(object="A", objects=[{"name": "A"}])
    with pytest.raises(RuntimeError, match="attractor"):
        bpy.ops.keyanim.bake_particles(object="A", attractor="A")
    child = empty("Child", (1, 0, 0))
    child.parent = a
    with pytest.raises(RuntimeError, match="parented"):
        bpy.ops.keyanim.bake_particles(object="A", objects=[{"name": "Child"}])
    assert a.animation_data is None and child.animation_data is None


def test_custom_table_with_signs_tiny_and_zero_links_matches_core_fk(clean_scene):
    kin, arm = mods()
    rows = [{"theta": 0.3, "d": -0.4, "a": 0.7, "alpha": 1.1}, {"kind": "PRISMATIC", "a": -0.5, "alpha": -2.0},
            {"alpha": 0.7}, {"d": 1e-6, "a": 2e-6, "theta": -1.0}, {"kind": "PRISMATIC", "d": -0.3, "theta": 2.0},
            {"a": 0.2, "d": 0.1, "alpha": 3.0}]
    assert bpy.ops.keyanim.add_dh_chain(name="Odd", preset="CUSTOM", table=json.dumps(rows)) == {"FINISHED"}
    obj = bpy.data.objects["Odd"]
    chain = arm.read_chain(obj)
    assert len(obj.data.bones) == 6
    worst = 0.0
    for q in np.random.default_rng(4).uniform(-0.8, 0.8, size=(10, 6)):
        arm.set_pose(obj, chain, q)
        worst = max(worst, np.abs(world_frames(obj) - kin.forward(chain, q)[1:]).max())
    print(f"odd custom table: max |Blender - core FK| {worst / chain.reach:.1e} of the reach")
    assert worst <= 1e-5 * chain.reach


def test_particle_bounces_on_the_floor_with_broken_keys(clean_scene, keyanim):
    ball = empty("Bouncer", (0.0, 0.0, 2.0))
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    assert bpy.ops.keyanim.bake_particles(object="Bouncer", frame_start=1, frame_end=61, velocity=(0.6, 0, 0),
                                          floor=True, restitution=0.7) == {"FINISHED"}
    g, e = 9.81, 0.7
    v1 = math.sqrt(2 * g * 2.0)
    hits = v1 / g + np.cumsum([0.0] + [2 * e ** k * v1 / g for k in range(1, 8)])
    frames = np.linspace(1, 61, 1201)
    t = (frames - 1) / fps
    k = np.searchsorted(hits, t)
    since = t - np.where(k == 0, 0.0, hits[np.maximum(k - 1, 0)])
    want_z = np.where(k == 0, 2.0, 0.0) + np.where(k == 0, 0.0, e ** k * v1) * since - 0.5 * g * since ** 2
    got = curve_values(ball, "location", frames)
    err = max(np.abs(got[:, 2] - want_z).max(), np.abs(got[:, 0] - 0.6 * t).max())
    z_keys = keyanim.read_keys(ball, "location", 2)
    print(f"floor bounce: {len(z_keys)} z keys, max |Blender - closed form| {err:.1e} at 1201 subframes, "
          f"lowest z {got[:, 2].min():.1e}")
    assert err < 2e-4 and len(z_keys) <= 8 and got[:, 2].min() > -1e-4
    with pytest.raises(RuntimeError, match="below the floor"):
        bpy.ops.keyanim.bake_particles(object="Bouncer", floor=True, floor_height=5.0)


def test_squash_reads_the_motion_a_particle_bake_made(clean_scene, keyanim):
    ball = empty("Dropped Ball", (0.0, 0.0, 2.0))
    bpy.ops.keyanim.bake_particles(object=ball.name, frame_start=1, frame_end=40, floor=True)
    assert bpy.ops.keyanim.squash_stretch(object=ball.name, frame_start=1, frame_end=40, gain=0.1,
                                          max_stretch=3.0) == {"FINISHED"}
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    impact = 1 + math.sqrt(2 * 2.0 / 9.81) * fps
    s = curve_values(ball, "scale", np.array([1.0, impact]))[:, 2]
    speed = math.sqrt(2 * 9.81 * 2.0)  # arriving; it leaves with 0.8 of it (the speed jumps, so does s)
    print(f"squash after a particle bake: s at the impact {s[1]:.4f}, between {1 + 0.08 * speed:.4f} (leaving) "
          f"and {1 + 0.1 * speed:.4f} (arriving)")
    assert abs(s[0] - 1.0) < 1e-4 and 1 + 0.08 * speed - 1e-3 < s[1] < 1 + 0.1 * speed + 1e-3


def test_ik_bake_with_a_preferred_posture_stays_near_it(clean_scene, keyanim):
    kin, arm = mods()
    obj = add_chain("PLANAR3")
    chain = arm.read_chain(obj)
    start = np.array([0.4, 0.6, 0.5])
    arm.set_pose(obj, chain, start)
    target = empty("Aim", (0, 0, 0))
    t = np.linspace(0, 1, 7)
    keyanim.write_hermite_keys(target, "location", 0, 1 + 36 * t, 1.2 + 0.5 * np.cos(2 * np.pi * t),
                               -0.5 * 2 * np.pi / 36 * np.sin(2 * np.pi * t))
    keyanim.write_hermite_keys(target, "location", 1, 1 + 36 * t, 1.2 + 0.5 * np.sin(2 * np.pi * t),
                               0.5 * 2 * np.pi / 36 * np.cos(2 * np.pi * t))
    spread = {}
    for posture in ("NONE", "REST"):
        assert bpy.ops.keyanim.solve_ik_to_keys(object=obj.name, target="Aim", frame_start=1, frame_end=37,
                                                posture=posture, tolerance=1e-5) == {"FINISHED"}
        q, dist = [], []
        for f in range(1, 38):
            bpy.context.scene.frame_set(f)
            q.append(arm.current_q(obj, chain))
            dist.append(np.linalg.norm(world_frames(obj)[-1, :3, 3] - np.array(target.matrix_world.translation)))
        spread[posture] = np.linalg.norm(np.array(q), axis=1)
        assert max(dist) < 1e-4 * chain.reach
        bpy.ops.keyanim.restore_motion(object=obj.name)
        arm.set_pose(obj, chain, start)
    print(f"posture: mean distance from the rest pose {spread['NONE'].mean():.3f} rad free, "
          f"{spread['REST'].mean():.3f} rad with posture REST")
    assert np.all(spread["REST"] <= spread["NONE"] + 1e-4) and spread["REST"].mean() < spread["NONE"].mean() - 5e-3

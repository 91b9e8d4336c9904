"""DH armatures evaluated by Blender (pose-bone world matrices) against core FK; IK baked to native joint
keys checked at every frame against the target; unreachable targets and bad input."""

from __future__ import annotations

import json
import math

import bpy
import numpy as np
import pytest

from conftest import module

PRESETS = ["PLANAR2", "PLANAR3", "SCARA", "ARM6"]


def mods():
    return module("keyanim_addon.core.kinematics"), module("keyanim_addon.blender.armature")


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


def test_keyed_joint_motion_plays_back_as_core_fk(clean_scene):
    kin, arm = mods()
    obj = add_chain("ARM6")
    chain = arm.read_chain(obj)
    frames = np.array([1.0, 11.0, 21.0, 31.0])
    q = np.array([[0, 0, 0, 0, 0, 0], [0.5, -0.4, 0.3, 0.8, -0.6, 0.2],
                  [-0.3, 0.6, -0.5, -0.7, 0.9, -0.4], [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]])
    slopes = np.gradient(q, frames, axis=0)
    arm.key_joints(obj, chain, frames, q, slopes)
    hermite_eval = module("keyanim_addon.core.hermite_fit").hermite_eval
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
    result = bpy.ops.keyanim.solve_ik_to_keys(armature_name="Chain", target="Target", frame_start=1,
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


def test_unreachable_target_warns_or_cancels(clean_scene, keyanim):
    kin, arm = mods()
    obj = add_chain("PLANAR2")
    target = bpy.data.objects.new("Far", None)
    bpy.context.scene.collection.objects.link(target)
    keyanim.write_hermite_keys(target, "location", 0, [1, 21], [1.0, 4.0], [0.15, 0.15])
    with pytest.raises(RuntimeError, match=r"unreachable on frames \d+-21"):
        bpy.ops.keyanim.solve_ik_to_keys(armature_name=obj.name, target="Far", frame_start=1, frame_end=21,
                                         on_unreachable="CANCEL")
    assert not keyanim.fcurves(obj)
    assert bpy.ops.keyanim.solve_ik_to_keys(armature_name=obj.name, target="Far", frame_start=1,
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
        bpy.ops.keyanim.solve_ik_to_keys(armature_name=obj.name, target="Nope")
    with pytest.raises(RuntimeError, match="not a KeyAnim DH armature"):
        bpy.ops.keyanim.solve_ik_to_keys(armature_name="Plain", target=obj.name)
    with pytest.raises(RuntimeError, match="frame_start < frame_end"):
        bpy.ops.keyanim.solve_ik_to_keys(armature_name=obj.name, target="Plain", frame_start=5, frame_end=5)
    assert obj.animation_data is None

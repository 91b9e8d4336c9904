"""bake_rigid_body and restore_rigid_body on studio files (issues 17 and 21): linked bodies refused with the
library named, library overrides handled as guard allows for the other key writers (an override whose action is
linked refused, naming the action; a plain override baked and restored), a linked collider only read, an action
shared by two objects changed for both and said so, locked or modified F-curves refused naming the channel, and
hostile values (nan, inf, 1e30, negative, too many frames or steps) refused before anything is computed, naming
the property and its value. Every refusal leaves the guard's fingerprint (every datablock, key and matrix) and
the scene's frame as they were."""

from __future__ import annotations

import math

import bpy
import numpy as np
import pytest

from .conftest import module, share_action
from .test_bodies import box, pose_through_blender

FLT_MAX = 3.4028234663852886e38


def _fingerprint() -> dict:
    scene = bpy.context.scene
    scene.frame_set(scene.frame_current)
    return module("keyanim_addon.blender.guard").fingerprint()


def _refused(call, match: str) -> str:
    """Run `call`, expecting a RuntimeError matching `match`, the file and the scene's frame unchanged."""
    frame = bpy.context.scene.frame_current
    before = _fingerprint()
    with pytest.raises(RuntimeError, match=match) as info:
        call()
    assert "Traceback" not in str(info.value)
    assert _fingerprint() == before and bpy.context.scene.frame_current == frame
    return str(info.value)


def keyed_brick(name: str = "Brick") -> bpy.types.Object:
    """A closed brick keyed on location at frames 1 and 30 (so it plays an action)."""
    brick = box(name, (0.4, 0.2, 0.1))
    for frame, z in ((1, 1.0), (30, 1.5)):
        brick.location.z = z
        brick.keyframe_insert("location", frame=frame)
    return brick


@pytest.fixture
def library(clean_scene, tmp_path):
    """A library .blend with the keyed brick 'Brick' (its action 'BrickAction'), the unkeyed brick 'Plain' and
    the slab 'Slab'; yields link(name, override=False), which links one into the open file (as a library override
    with override=True)."""
    bricks = {keyed_brick(), box("Plain", (0.4, 0.2, 0.1)), box("Slab", (4.0, 4.0, 0.2), (0.0, 0.0, -0.1))}
    bpy.data.objects["Brick"].animation_data.action.name = "BrickAction"
    path = str(tmp_path / "lib.blend")
    bpy.data.libraries.write(path, bricks, fake_user=True)
    for obj in bricks:
        action = obj.animation_data.action if obj.animation_data else None
        mesh = obj.data
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)
        if action is not None:
            bpy.data.actions.remove(action)

    def link(name: str, override: bool = False) -> bpy.types.Object:
        with bpy.data.libraries.load(path, link=True) as (_src, dst):
            dst.objects = [name]
        linked = dst.objects[0]
        bpy.context.scene.collection.objects.link(linked)
        return linked.override_create(remap_local_usages=True) if override else linked

    yield link
    for lib in list(bpy.data.libraries):
        bpy.data.libraries.remove(lib)


@pytest.mark.parametrize("call", ["bake_rigid_body", "restore_rigid_body"])
def test_a_linked_body_is_refused_naming_the_library(keyanim, library, call):
    obj = library("Brick")
    bpy.context.scene.frame_set(4)
    message = _refused(lambda: getattr(keyanim, call)(obj), r"object 'Brick' is linked from library .*lib\.blend")
    assert "make it local or a library override first" in message


def test_a_linked_body_among_local_ones_is_refused_and_the_local_ones_keep_their_keys(keyanim, library):
    local = keyed_brick("Local")
    linked = library("Plain")
    _refused(lambda: keyanim.bake_rigid_body([local, linked], frame_start=1, frame_end=20),
             r"object 'Plain' is linked from library .*lib\.blend")


def test_an_override_whose_action_is_linked_is_refused_naming_the_action(keyanim, library):
    """As for the other key writers (test_hostile): an override's keys would be reloaded from the library."""
    obj = library("Brick", override=True)
    assert obj.library is None and obj.animation_data.action.library is not None
    _refused(lambda: keyanim.bake_rigid_body(obj, frame_start=1, frame_end=20),
             r"plays action 'BrickAction', which is linked from library .*lib\.blend")
    _refused(lambda: keyanim.restore_rigid_body(obj), r"plays action 'BrickAction', which is linked from library")


def test_a_plain_override_is_baked_and_restored_and_the_library_data_is_untouched(keyanim, library):
    """An override without an action is editable (guard.editable_animation allows it, as add_deformer does on
    overrides): the bake gives it a local action whose keys Blender evaluates on the free-fall parabola (measured
    5.1e-7 at whole and half frames over 20 frames, on 5.0.1 and 4.3), the linked mesh and object stay as they
    were, and restore takes the keys away again."""
    obj = library("Plain", override=True)
    assert obj.override_library is not None and obj.data.library is not None
    z0 = float(obj.matrix_world.translation.z)
    linked_before = {k: v for k, v in _fingerprint().items() if not k.endswith("/")}
    keyanim.bake_rigid_body(obj, frame_start=1, frame_end=21, velocity=(0.5, 0.0, 3.0), tolerance=1e-6)
    assert obj.animation_data.action.library is None
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    frames = np.arange(1.0, 21.01, 0.5)
    _, locs = pose_through_blender(obj, frames)
    t = (frames - 1.0) / fps
    closed = np.stack([0.5 * t, 0.0 * t, z0 + 3.0 * t - 0.5 * 9.81 * t * t], axis=1)
    assert np.abs(locs - closed).max() < 2e-6
    linked_after = {k: v for k, v in _fingerprint().items() if not k.endswith("/")}
    assert linked_before and linked_after == linked_before
    keyanim.restore_rigid_body(obj)
    assert "keyanim_rigid_body" not in obj
    assert not list(module("keyanim_addon.blender.compat").fcurves(obj))


def test_a_linked_collider_is_only_read(keyanim, library):
    """A collider linked from a library is sampled, not changed: a local brick dropped onto the linked slab hits it
    (the contact reported) and is never below its top at the frames (lowest vertex 3.6e-3 above it, measured on
    5.0.1 and 4.3; the bound 1e-4 below), and the slab's data is as it was."""
    slab = library("Slab")
    brick = box("Drop", (0.4, 0.2, 0.1))
    brick.location.z = 0.3
    linked_before = {k: v for k, v in _fingerprint().items() if not k.endswith("/")}
    keyanim.bake_rigid_body(brick, frame_start=1, frame_end=14, colliders=[slab])
    assert "Drop×Slab" in bpy.context.scene.keyanim.last_report
    lowest = []
    for frame in range(1, 15):
        bpy.context.scene.frame_set(frame)
        m = np.array(brick.matrix_world)
        v = np.array([tuple(p.co) for p in brick.data.vertices])
        lowest.append(float((v @ m[:3, :3].T + m[:3, 3])[:, 2].min()))
    assert min(lowest) > -1e-4 and lowest[0] > 0.2
    assert {k: v for k, v in _fingerprint().items() if not k.endswith("/")} == linked_before


def test_a_shared_action_changes_both_users_and_the_report_names_the_other(keyanim, clean_scene):
    """The brick's action is played by 'Twin' too (the same slot on 4.4+): the bake's keys reach Twin, and the
    report says so, naming it (as bake_spring does)."""
    brick = keyed_brick()
    twin = bpy.data.objects.new("Twin", None)
    bpy.context.scene.collection.objects.link(twin)
    share_action(twin, brick)
    twin.rotation_mode = "QUATERNION"
    keyanim.bake_rigid_body(brick, frame_start=1, frame_end=20, angular_velocity=(0.0, 2.0, 0.0))
    report = bpy.context.scene.keyanim.last_report
    assert "action 'BrickAction' is shared, so 'Twin' changed too" in report
    for frame in (1, 7, 13.5, 20):
        bpy.context.scene.frame_set(int(frame), subframe=frame % 1)
        assert np.allclose(twin.location, brick.location, atol=0) and \
            np.allclose(twin.rotation_quaternion, brick.rotation_quaternion, atol=0)
    assert brick.location.z != pytest.approx(1.0)   # it flew: the keys are the bake's, not the old ones


@pytest.mark.parametrize("path, index", [("location", 1), ("rotation_quaternion", 2)])
def test_a_locked_fcurve_is_refused_naming_the_channel(keyanim, clean_scene, path, index):
    brick = keyed_brick()
    brick.rotation_mode = "QUATERNION"
    brick.keyframe_insert("rotation_quaternion", frame=1)
    compat = module("keyanim_addon.blender.compat")
    compat.find_fcurve(brick, path, index).lock = True
    _refused(lambda: keyanim.bake_rigid_body(brick, frame_start=1, frame_end=20),
             rf"F-curve {path}\[{index}\] is locked")


def test_an_fcurve_with_an_active_modifier_is_refused_and_a_muted_one_is_baked(keyanim, clean_scene):
    brick = keyed_brick()
    modifier = module("keyanim_addon.blender.compat").find_fcurve(brick, "location", 2).modifiers.new("NOISE")
    _refused(lambda: keyanim.bake_rigid_body(brick, frame_start=1, frame_end=20),
             r"F-curve location\[2\] has active modifiers \('Noise'\)")
    modifier.mute = True
    keyanim.bake_rigid_body(brick, frame_start=1, frame_end=20)
    assert "keyanim_rigid_body" in brick


def test_a_locked_joint_channel_is_refused(keyanim, clean_scene):
    """A jointed bake keys the joint Empty: a locked F-curve there (the hinge's angle about y) is refused too."""
    from .test_joints_bake import hanging_rods

    base = box("Base", (0.3, 0.3, 0.1), (0.0, 0.0, 0.05))
    rods, pivots = hanging_rods([0.6])
    empty = keyanim.add_joint(rods[0], base, "HINGE", axis="Y", use_pivot=True, pivot=tuple(pivots[0]))
    empty.keyframe_insert("rotation_euler", index=1, frame=1)
    module("keyanim_addon.blender.compat").find_fcurve(empty, "rotation_euler", 1).lock = True
    _refused(lambda: keyanim.bake_rigid_body(rods[0], frame_start=1, frame_end=20),
             r"F-curve rotation_euler\[1\] is locked")


@pytest.fixture
def never_computed(monkeypatch):
    """The integrators of the three paths replaced by a failure: a refusal must come before any of them."""
    calls: list = []

    def fail(*_args, **_kwargs):
        calls.append(True)
        raise AssertionError("integrated before the refusal")

    for name, fn in (("keyanim_addon.core.dynamics.rigid", "simulate"),
                     ("keyanim_addon.core.dynamics.rigid_contact", "simulate"),
                     ("keyanim_addon.blender.dynamics.joint_bake", "simulate"),
                     ("keyanim_addon.blender.dynamics.joint_bake", "sample_parents"),
                     ("keyanim_addon.blender.dynamics.colliders", "sample")):
        monkeypatch.setattr(module(name), fn, fail)
    yield calls
    assert not calls


HOSTILE = [
    (dict(velocity=(math.nan, 0.0, 0.0)), r"Velocity is nan"),
    (dict(velocity=(0.0, math.inf, 0.0)), r"Velocity is inf"),
    (dict(velocity=(0.0, 0.0, -FLT_MAX)), r"Velocity is -inf"),
    (dict(velocity=(1e30, 0.0, 0.0)), r"Velocity is 1e\+30: .*past the key limit of 1e\+09"),
    (dict(gravity=(0.0, 0.0, -1e30)), r"Gravity is 1e\+30: .*past the key limit of 1e\+09"),
    (dict(angular_velocity=(1e30, 0.0, 0.0)), r"Angular Velocity is 1e\+30 rad/s"),
    (dict(angular_velocity=(0.0, 1e4, 0.0)), r"Angular Velocity is 10000 rad/s"),
    (dict(density=-5.0), r"density must be positive, got -5"),
    (dict(density=math.nan), r"Density is nan"),
    (dict(mass=-1.0), r"mass must be positive .*got -1"),
    (dict(mass=math.inf), r"Mass is inf"),
    (dict(frame_end=1_000_000), r"Frames: 1,000,000 exceeds the limit of 100,000"),
    (dict(frame_start=-2_000_000), r"Frame Start is -2000000: the least accepted is -1048574"),
    (dict(ground_height=math.nan, ground=True), r"Ground Height is nan"),
]


@pytest.mark.parametrize("kwargs, match", HOSTILE, ids=[m.split(" is")[0].split(":")[0] + "=" + repr(
    next(iter(k.values()))) for k, m in HOSTILE])
def test_hostile_values_are_refused_before_anything_is_computed(keyanim, clean_scene, never_computed, kwargs, match):
    brick = box("Brick", (0.4, 0.2, 0.1))
    args = dict(frame_start=1, frame_end=20)
    args.update(kwargs)
    _refused(lambda: keyanim.bake_rigid_body(brick, **args), match)


@pytest.mark.parametrize("kwargs, match", [
    (dict(frame_end=1_000_000), r"Frames: 1,000,000 exceeds the limit of 100,000"),
    (dict(velocity=(0.0, 1e30, 0.0)), r"Velocity is 1e\+30"),
    (dict(angular_velocity=(0.0, 1e30, 0.0)), r"Angular Velocity is 1e\+30 rad/s")])
def test_a_jointed_bake_of_hostile_values_is_refused_before_sampling(keyanim, clean_scene, never_computed, kwargs,
                                                                     match):
    """Before: a million-frame jointed bake first set the scene to every frame to sample the joint's parent."""
    from .test_joints_bake import hanging_rods

    base = box("Base", (0.3, 0.3, 0.1), (0.0, 0.0, 0.05))
    rods, pivots = hanging_rods([0.6])
    keyanim.add_joint(rods[0], base, "HINGE", axis="Y", use_pivot=True, pivot=tuple(pivots[0]))
    _refused(lambda: keyanim.bake_rigid_body(rods[0], frame_start=1, **kwargs), match)

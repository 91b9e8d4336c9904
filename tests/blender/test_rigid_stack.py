"""Free rigid bodies baked together by keyanim.bake_rigid_body collide with each other (core.dynamics.body_contact,
issue 17): two boxes dropped one on the other, evaluated through Blender's keys at every frame, stack and are never
inside each other (the separating-axis test on Blender's evaluated meshes); the contacts name the other body; they
stack on a floor mesh collider as on the ground. A body that is not convex meeting another is refused with nothing
changed."""

from __future__ import annotations

import json
import time

import bpy
import numpy as np
import pytest

from .test_bodies import box
from .test_cancel import background  # noqa: F401 (the fixture)
from .test_rigid_edges import sat_depth, world_vertices
from .test_rigid_studio import _refused


def boxes_depth(a: bpy.types.Object, b: bpy.types.Object) -> float:
    """How deep two box objects are inside each other as Blender evaluates them now (0 apart): the separating-axis
    test on their world vertices along both boxes' face normals and the 9 cross products of their edges."""
    va, vb = world_vertices(a), world_vertices(b)
    ra = np.array(a.matrix_world)[:3, :3]
    rb = np.array(b.matrix_world)[:3, :3]
    ra, rb = ra / np.linalg.norm(ra, axis=0), rb / np.linalg.norm(rb, axis=0)
    axes = np.concatenate([ra.T, rb.T, np.cross(ra.T[:, None], rb.T[None]).reshape(-1, 3)])
    return sat_depth(va, vb, axes)


@pytest.mark.parametrize("offset, turn", [((0.0, 0.0), 0.0), ((0.12, -0.08), 0.3)])
def test_two_boxes_baked_together_stack(keyanim, clean_scene, offset, turn):
    """Two 0.5 m boxes, the upper one 0.3 m above the lower (corner on corner, or shifted and turned 0.3 rad about
    z so that only edges cross), baked together with the ground over 48 frames: at every frame, as Blender evaluates
    the keys, they are never inside each other by more than 1e-4 m (measured 2e-15 m; the keys' fit within 1e-5 m
    and 0.01°), the upper one ends on the lower's top within 1e-4 m (measured 1e-7), not turned, and the contacts
    list the lower box as what the upper one hit."""
    low, high = box("Low", (0.5, 0.5, 0.5)), box("High", (0.5, 0.5, 0.5))
    low.location = (0.0, 0.0, 0.25)
    high.location = (offset[0], offset[1], 1.05)
    high.rotation_euler = (0.0, 0.0, turn)
    start = time.perf_counter()
    keyanim.bake_rigid_body([low, high], frame_start=1, frame_end=49, ground=True, tolerance=1e-5,
                            error_bound=0.01)
    seconds = time.perf_counter() - start
    scene = bpy.context.scene
    depth, bottom = [], []
    for f in range(1, 50):
        scene.frame_set(f)
        depth.append(boxes_depth(low, high))
        bottom.append(world_vertices(high)[:, 2].min())
    depth = np.array(depth)
    contacts = json.loads(scene["keyanim_rigid_contacts"])
    report = scene.keyanim.last_report
    print(f"stack {offset} {turn}: deepest {depth.max():.1e} m, upper's bottom at the end {bottom[-1]:.7f} (0.5), "
          f"lower's bottom {world_vertices(low)[:, 2].min():.1e}; {seconds * 1000 / 48:.0f} ms a frame; "
          f"{report.splitlines()[-1][:90]}")
    assert depth.max() <= 1e-4
    assert abs(bottom[-1] - 0.5) <= 1e-4 and abs(world_vertices(low)[:, 2].min()) <= 1e-4
    assert abs(high.matrix_world.to_euler().z - turn) <= 1e-3
    assert {c["collider"] for c in contacts if c["body"] == "High"} == {"Low"}
    assert {"Low", "High"} <= {c["collider"] for c in contacts}
    assert "High×Low" in report


def _bake_on(keyanim, low, high, floor) -> tuple[np.ndarray, float]:
    """Bake the two boxes together over frames 1-49 onto the collider `floor` (keys within 1e-5 m and 0.01°):
    per frame the deepest either box is inside the other or the floor as Blender evaluates the keys, and the
    bake's seconds."""
    start = time.perf_counter()
    keyanim.bake_rigid_body([low, high], frame_start=1, frame_end=49, colliders=[floor], tolerance=1e-5,
                            error_bound=0.01)
    seconds = time.perf_counter() - start
    depth = []
    for f in range(1, 50):
        bpy.context.scene.frame_set(f)
        depth.append(max(boxes_depth(low, high), boxes_depth(low, floor), boxes_depth(high, floor)))
    return np.array(depth), seconds


def test_two_boxes_stack_on_a_floor_mesh_collider(keyanim, clean_scene):
    """Two 0.5 m boxes baked together onto a floor mesh given as a collider (a 2 × 2 × 0.2 m box, no ground option)
    over 48 frames (restitution 0), the lower one dropped 0.05 m onto the floor: at every frame, as Blender
    evaluates the keys, never inside each other or the floor by more than 1e-4 m (the separating-axis test on
    Blender's evaluated meshes; measured 5.5e-6 m: the keys fit within 1e-5 m), the upper one ends on the lower's
    top within 1e-4 m, the lower on the floor; the contacts name the lower box as what the upper one hit, the floor
    and the upper box as what the lower one hit."""
    low, high = box("Low", (0.5, 0.5, 0.5)), box("High", (0.5, 0.5, 0.5))
    low.location, high.location = (0.0, 0.0, 0.3), (0.1, -0.05, 1.05)
    high.rotation_euler = (0.0, 0.0, 0.3)
    floor = box("Floor", (2.0, 2.0, 0.2), (0.0, 0.0, -0.1))
    for obj in (low, high):
        obj.keyanim_body.restitution = 0.0
    depth, seconds = _bake_on(keyanim, low, high, floor)
    contacts = json.loads(bpy.context.scene["keyanim_rigid_contacts"])
    print(f"floor mesh stack: deepest {depth.max():.1e} m, upper's bottom {world_vertices(high)[:, 2].min():.7f} "
          f"(0.5), lower's {world_vertices(low)[:, 2].min():.1e}; {seconds * 1000 / 48:.0f} ms a frame")
    assert depth.max() <= 1e-4
    assert abs(world_vertices(high)[:, 2].min() - 0.5) <= 1e-4 and abs(world_vertices(low)[:, 2].min()) <= 1e-4
    assert {c["collider"] for c in contacts if c["body"] == "High"} == {"Low"}
    assert {c["collider"] for c in contacts if c["body"] == "Low"} == {"Floor", "High"}


def test_a_keyed_platform_lifts_a_stack_baked_together(keyanim, clean_scene):
    """Two 0.5 m boxes stacked at rest on a keyed platform collider (a 2 × 2 × 0.2 m box keyed to rise 0.3 m
    between frames 10 and 30), baked together over 48 frames: at every frame, as Blender evaluates the keys of the
    boxes and the platform, never inside each other or the platform by more than 1e-4 m (separating axes; measured
    4.6e-6 m: the keys fit within 1e-5 m), and at the end on top of it, 0.3 m higher, within 1e-4 m (measured
    1e-7 m)."""
    low, high = box("Low", (0.5, 0.5, 0.5)), box("High", (0.5, 0.5, 0.5))
    low.location, high.location = (0.0, 0.0, 0.25), (0.05, 0.0, 0.75)
    high.rotation_euler = (0.0, 0.0, 0.2)
    floor = box("Platform", (2.0, 2.0, 0.2), (0.0, 0.0, -0.1))
    for obj in (low, high):
        obj.keyanim_body.restitution = 0.0
    for frame, z in ((10, 0.0), (30, 0.3)):
        floor.location.z = z
        floor.keyframe_insert("location", index=2, frame=frame)
    bpy.context.scene.frame_set(1)
    depth, seconds = _bake_on(keyanim, low, high, floor)
    print(f"keyed platform: deepest {depth.max():.1e} m, lower's bottom {world_vertices(low)[:, 2].min():.7f} (0.3), "
          f"upper's {world_vertices(high)[:, 2].min():.7f} (0.8); {seconds * 1000 / 48:.0f} ms a frame")
    assert depth.max() <= 1e-4
    assert abs(world_vertices(low)[:, 2].min() - 0.3) <= 1e-4 and abs(world_vertices(high)[:, 2].min() - 0.8) <= 1e-4


def test_meeting_bodies_that_cannot_be_solved_are_refused(keyanim, clean_scene):
    """A dented box (not convex) falling on another is refused, the file unchanged. With a floor collider 3 m away
    two boxes stack as on the ground alone (within 1e-9 m at every frame)."""
    low, high = box("Low", (0.5, 0.5, 0.5)), box("High", (0.5, 0.5, 0.5))
    low.location, high.location = (0.0, 0.0, 0.25), (0.0, 0.0, 1.05)
    floor = box("Floor", (2.0, 2.0, 0.2), (0.0, 0.0, -0.1))
    floor.location.x = 3.0
    bpy.context.view_layer.update()
    keyanim.bake_rigid_body([low, high], frame_end=30, ground=True, colliders=[floor])
    scene = bpy.context.scene
    far = []
    for f in range(1, 31):
        scene.frame_set(f)
        far.append(np.array(high.matrix_world))
    keyanim.restore_rigid_body([low, high])
    bpy.data.objects.remove(floor)
    keyanim.bake_rigid_body([low, high], frame_end=30, ground=True)
    alone = []
    for f in range(1, 31):
        scene.frame_set(f)
        alone.append(np.array(high.matrix_world))
    assert float(np.abs(np.array(far) - np.array(alone)).max()) <= 1e-9
    keyanim.restore_rigid_body([low, high])
    high.data.vertices[0].co = [0.5 * c for c in high.data.vertices[0].co]
    _refused(lambda: keyanim.bake_rigid_body([low, high], frame_end=30, ground=True),
             "'High' is not convex")


def test_bodies_that_never_meet_are_baked_as_before(keyanim, clean_scene):
    """Two boxes dropped side by side 2 m apart meet nothing but the ground: each comes to rest on it as when baked
    alone (its keys at every frame within 1e-6 m of the single bake's), and no contact names the other."""
    a, b = box("A", (0.5, 0.5, 0.5)), box("B", (0.5, 0.5, 0.5))
    a.location, b.location = (0.0, 0.0, 1.0), (2.0, 0.0, 1.5)
    keyanim.bake_rigid_body([a, b], frame_end=30, ground=True)
    scene = bpy.context.scene
    together = []
    for f in range(1, 31):
        scene.frame_set(f)
        together.append(np.array(b.matrix_world))
    contacts = json.loads(scene["keyanim_rigid_contacts"])
    keyanim.restore_rigid_body(b)
    keyanim.bake_rigid_body(b, frame_end=30, ground=True)
    alone = []
    for f in range(1, 31):
        scene.frame_set(f)
        alone.append(np.array(b.matrix_world))
    off = float(np.abs(np.array(together) - np.array(alone)).max())
    print(f"apart: B together vs alone {off:.1e}")
    assert off <= 1e-6
    assert {c["collider"] for c in contacts} == {"ground"}


def test_esc_during_the_bodies_run_together_cancels_with_nothing_written(keyanim, clean_scene, background):
    """Esc pressed while the bake integrates the two boxes together (after the first run's 384 steps, in the
    thread): the bake is cancelled, the file (every datablock, key and matrix) and the scene's frame as before."""
    from .conftest import module

    modal, guard = module("operators.modal"), module("keyanim_addon.blender.guard")
    together = module("keyanim_addon.core.dynamics.body_contact")
    low, high = box("Low", (0.5, 0.5, 0.5)), box("High", (0.5, 0.5, 0.5))
    low.location, high.location = (0.0, 0.0, 0.25), (0.0, 0.0, 1.05)
    original, steps = modal.Job.step, []

    def step(job, done):
        steps.append(done)
        if len(steps) == 384 + 20:            # 20 steps into the group's run
            assert not job.handle("ESC", "PRESS")
        original(job, done)

    run = together.simulate
    runs: list = []
    modal.Job.step = step
    together.simulate = lambda *a, **k: runs.append(True) or run(*a, **k)
    try:
        bpy.context.scene.frame_set(5)
        before = guard.fingerprint()
        assert background(bpy.ops.keyanim.bake_rigid_body, objects=[{"name": "Low"}, {"name": "High"}],
                          frame_end=49, ground=True) == {"CANCELLED"}
    finally:
        modal.Job.step, together.simulate = original, run
    assert runs == [True] and len(steps) == 384 + 20      # stopped inside the group's run, at that step
    assert guard.fingerprint() == before and bpy.context.scene.frame_current == 5

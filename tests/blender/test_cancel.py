"""Esc cancels a long bake (issue 21): the spring and particle bakes run in the background as invoke runs them
(operators.modal: checks here, the computation in a thread, the writes here); an Esc event handed to the running
job while it computes cancels it with the file's fingerprint unchanged; a run to the end writes exactly the keys
`execute` writes. Headless Blender calls execute for 'INVOKE_DEFAULT' (no window), so the `background` fixture
routes the operator call to the mixin's background run, which invoke uses without the timer."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import threading
from pathlib import Path

import bpy
import numpy as np
import pytest

from .conftest import module


def keyed_empty(name: str) -> bpy.types.Object:
    """An empty whose X location is keyed 0 → 2 → 0 over frames 1, 20, 40."""
    obj = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(obj)
    for frame, x in ((1, 0.0), (20, 2.0), (40, 0.0)):
        obj.location.x = x
        obj.keyframe_insert("location", index=0, frame=frame)
    return obj


def props(obj: bpy.types.Object) -> dict:
    return {k: repr(v.to_dict() if hasattr(v, "to_dict") else v) for k, v in obj.items()}


def all_keys(obj: bpy.types.Object) -> dict:
    compat = module("keyanim_addon.blender.compat")
    out = {}
    for fc in compat.fcurves(obj):
        co = np.empty(2 * len(fc.keyframe_points))
        fc.keyframe_points.foreach_get("co", co)
        hl, hr = np.empty_like(co), np.empty_like(co)
        fc.keyframe_points.foreach_get("handle_left", hl)
        fc.keyframe_points.foreach_get("handle_right", hr)
        out[(fc.data_path, fc.array_index)] = (co.tobytes(), hl.tobytes(), hr.tobytes())
    return out


@pytest.fixture
def steps_seen():
    """Job.step wrapped: records whether each progress step ran in the main thread; with `esc` appended first,
    an ESC press reaches the job at the first step in the worker thread (as the modal handler passes it)."""
    modal = module("operators.modal")
    original = modal.Job.step
    seen: list = []
    esc: list = []

    def step(job, done):
        seen.append(threading.current_thread() is threading.main_thread())
        if esc and seen.count(False) == 1 and not seen[-1]:
            assert not job.handle("ESC", "PRESS")     # still computing: the event cancels, the job runs on
        original(job, done)

    modal.Job.step = step
    yield seen, esc
    modal.Job.step = original


@pytest.fixture
def esc_at_first_step(steps_seen):
    seen, esc = steps_seen
    esc.append(True)
    return seen


@pytest.fixture
def background():
    """bpy.ops.keyanim.bake_spring / bake_particles / solve_ik_to_keys / bake_rigid_body run as
    BackgroundBake.background (Blender looks the method up on the class at each call); `run(op, **kw)` calls one
    that way, `op(**kw)` still executes synchronously."""
    classes = [bpy.types.KEYANIM_OT_bake_spring, bpy.types.KEYANIM_OT_bake_particles,
               bpy.types.KEYANIM_OT_solve_ik_to_keys, bpy.types.KEYANIM_OT_bake_rigid_body]
    modal = module("operators.modal")
    routed: list = []

    def execute(self, context):
        return modal.BackgroundBake.background(self, context) if routed else modal.BackgroundBake.execute(self, context)

    own = {cls: cls.__dict__.get("execute") for cls in classes}
    for cls in classes:
        cls.execute = execute

    def run(op, **kw):
        routed.append(True)
        try:
            return op(**kw)
        finally:
            routed.clear()

    yield run
    for cls, fn in own.items():
        if fn is None:
            del cls.execute
        else:
            cls.execute = fn


SPRING = dict(frame_start=1, frame_end=60, frequency=1.5, damping_ratio=0.2)


def test_esc_cancels_the_spring_bake_with_the_file_unchanged(clean_scene, background, esc_at_first_step):
    guard = module("keyanim_addon.blender.guard")
    obj = keyed_empty("Swing")
    before = guard.fingerprint()
    result = background(bpy.ops.keyanim.bake_spring, object=obj.name, **SPRING)
    assert result == {"CANCELLED"}
    assert esc_at_first_step == [False]         # computed in the worker thread, stopped at its first step
    assert guard.fingerprint() == before
    assert module("operators.modal").Job.current is None


def test_esc_cancels_the_particle_bake_with_the_file_unchanged(clean_scene, background, esc_at_first_step):
    guard = module("keyanim_addon.blender.guard")
    a, b = keyed_empty("A"), keyed_empty("B")
    b.location.y = 1.0
    before = guard.fingerprint()
    result = background(bpy.ops.keyanim.bake_particles, object=a.name, frame_start=1, frame_end=40,
                                            gravity=(0.0, 0.0, -9.81))
    assert result == {"CANCELLED"}
    assert esc_at_first_step == [False]
    assert guard.fingerprint() == before


def test_an_invoked_spring_bake_writes_exactly_the_keys_of_execute(clean_scene, background, steps_seen):
    one, two = keyed_empty("One"), keyed_empty("Two")
    assert background(bpy.ops.keyanim.bake_spring, object=one.name, **SPRING) == {"FINISHED"}
    assert steps_seen[0] and not any(steps_seen[0])   # every step in the worker thread
    assert bpy.ops.keyanim.bake_spring(object=two.name, **SPRING) == {"FINISHED"}
    assert all_keys(one) == all_keys(two)
    assert props(one) == props(two) and props(one)   # the recipe too


def test_an_invoked_particle_bake_writes_exactly_the_keys_of_execute(clean_scene, background, steps_seen):
    one, two = keyed_empty("One"), keyed_empty("Two")
    kw = dict(frame_start=1, frame_end=30, gravity=(0.0, 0.0, -9.81))
    assert background(bpy.ops.keyanim.bake_particles, object=one.name, **kw) == {"FINISHED"}
    assert steps_seen[0] and not any(steps_seen[0])
    assert bpy.ops.keyanim.bake_particles(object=two.name, **kw) == {"FINISHED"}
    assert all_keys(one) == all_keys(two)


def ik_scene() -> tuple:
    """Two PLANAR3 chains and a target keyed along x at y = 1."""
    bpy.ops.keyanim.add_dh_chain(name="Arm", preset="PLANAR3")
    bpy.ops.keyanim.add_dh_chain(name="Arm2", preset="PLANAR3")
    goal = keyed_empty("Goal")
    goal.location.y = 1.0
    return bpy.data.objects["Arm"], bpy.data.objects["Arm2"], goal


IK = dict(frame_start=1, frame_end=40, tolerance=1e-4)


def test_esc_cancels_the_ik_bake_with_the_file_unchanged(clean_scene, background, esc_at_first_step):
    guard = module("keyanim_addon.blender.guard")
    arm, _, goal = ik_scene()
    before = guard.fingerprint()
    assert background(bpy.ops.keyanim.solve_ik_to_keys, object=arm.name, target=goal.name, **IK) == {"CANCELLED"}
    assert esc_at_first_step == [True] * 40 + [False]   # 40 frames sampled here, cancelled at the thread's first step
    assert guard.fingerprint() == before


def test_an_invoked_ik_bake_writes_exactly_the_keys_of_execute(clean_scene, background, steps_seen):
    one, two, goal = ik_scene()
    assert background(bpy.ops.keyanim.solve_ik_to_keys, object=one.name, target=goal.name, **IK) == {"FINISHED"}
    assert steps_seen[0] == [True] * 40 + [False, False]   # 40 frames sampled here, the solve and fit in the thread
    assert bpy.ops.keyanim.solve_ik_to_keys(object=two.name, target=goal.name, **IK) == {"FINISHED"}
    assert all_keys(one) and all_keys(one) == all_keys(two)


def test_an_invoked_bake_refused_by_its_checks_changes_nothing(clean_scene, background):
    guard = module("keyanim_addon.blender.guard")
    obj = keyed_empty("Swing")
    before = guard.fingerprint()
    with pytest.raises(RuntimeError, match="frame"):
        background(bpy.ops.keyanim.bake_spring, object=obj.name, frame_start=5, frame_end=5)
    assert guard.fingerprint() == before


def rigid_scene(path: str) -> tuple[dict, list, int]:
    """A rigid bake of each of bake_rigid_body's paths: its operator arguments, the objects it keys and the
    progress steps Blender's own frames take in the main thread before the computation starts (the colliders'
    and the kinematic parents' frames, sampled before the numpy-only computation). Free: a
    spinning brick thrown up; contacts: a tilted brick dropped onto a floor box named as a collider; ground: the
    same brick onto the level ground; jointed: a rod hinged to a base (a kinematic parent); jointed_collider: the
    same over a floor box."""
    from .test_bodies import box
    from .test_joints_bake import hanging_rods

    if path.startswith("jointed"):
        base = box("Base", (0.3, 0.3, 0.1), (0.0, 0.0, 0.05))
        rods, pivots = hanging_rods([0.6])
        assert bpy.ops.keyanim.add_joint(object=rods[0].name, target=base.name, kind="HINGE", axis="Y",
                                         use_pivot=True, pivot=tuple(pivots[0])) == {"FINISHED"}
        empty = next(o for o in bpy.data.objects if o.type == "EMPTY")
        kwargs = dict(object=rods[0].name, frame_start=1, frame_end=24, density=500.0)
        if path == "jointed":
            return kwargs, [rods[0], empty], 24
        floor = box("Floor", (4.0, 4.0, 0.2), (0.0, 0.0, -1.3))
        return dict(kwargs, frame_end=12, colliders=[{"name": floor.name}]), [rods[0], empty], 24
    brick = box("Brick", (0.4, 0.2, 0.1))
    brick.location.z = 2.0 if path == "free" else 0.8
    brick.rotation_euler = (0.3, 0.2, 0.1)
    bpy.context.view_layer.update()
    if path == "free":
        return dict(object=brick.name, frame_start=1, frame_end=30, velocity=(1.0, 0.0, 2.0),
                    angular_velocity=(0.0, 3.0, 1.0)), [brick], 0
    if path == "ground":
        return dict(object=brick.name, frame_start=1, frame_end=14, ground=True), [brick], 0
    floor = box("Floor", (4.0, 4.0, 0.2), (0.0, 0.0, -0.1))
    return dict(object=brick.name, frame_start=1, frame_end=14, colliders=[{"name": floor.name}]), [brick, floor], 14


RIGID_PATHS = ["free", "contacts", "ground", "jointed", "jointed_collider"]


@pytest.fixture
def reads_done(monkeypatch):
    """Per started job: its progress when Job.start returned to the caller and whether it computes in a thread."""
    modal = module("operators.modal")
    original, seen = modal.Job.start, []

    def start(job, threaded=True):
        out = original(job, threaded)
        seen.append((job.done, job.thread is not None))
        return out

    monkeypatch.setattr(modal.Job, "start", start)
    return seen


@pytest.mark.parametrize("path", RIGID_PATHS)
def test_esc_cancels_a_rigid_bake_with_the_file_and_frame_unchanged(clean_scene, background, esc_at_first_step,
                                                                    path):
    """Esc at the computation's first step in the thread (free: after the integration; contacts and jointed: after
    Blender's frames were sampled in the main thread, at the first integration step; ground: the first contact
    step): nothing written, the frame put back."""
    guard = module("keyanim_addon.blender.guard")
    kwargs, _, here = rigid_scene(path)
    bpy.context.scene.frame_set(7)
    before = guard.fingerprint()
    assert background(bpy.ops.keyanim.bake_rigid_body, **kwargs) == {"CANCELLED"}
    assert esc_at_first_step == [True] * here + [False]   # Blender's frames sampled in the main thread first
    assert guard.fingerprint() == before and bpy.context.scene.frame_current == 7
    assert module("operators.modal").Job.current is None


@pytest.mark.parametrize("path", RIGID_PATHS)
def test_an_invoked_rigid_bake_writes_exactly_the_keys_of_execute(clean_scene, background, steps_seen, reads_done,
                                                                  path):
    """The bake computed in the thread writes the keys and recipe that execute writes (restored in between), and
    Blender's frames (colliders, kinematic parents) were sampled before the main thread went on."""
    kwargs, objs, here = rigid_scene(path)
    assert background(bpy.ops.keyanim.bake_rigid_body, **kwargs) == {"FINISHED"}
    assert steps_seen[0][:here + 1] == [True] * here + [False] and not any(steps_seen[0][here:])
    done, threaded = reads_done[0]
    assert threaded and done >= here, reads_done   # Blender's frames all read before the thread started
    threaded_keys, threaded_props = [all_keys(o) for o in objs], [props(o) for o in objs]
    assert threaded_keys[-1 if path.startswith("jointed") else 0] and threaded_props[0]
    assert bpy.ops.keyanim.restore_rigid_body(object=kwargs["object"]) == {"FINISHED"}
    assert bpy.ops.keyanim.bake_rigid_body(**kwargs) == {"FINISHED"}
    assert [all_keys(o) for o in objs] == threaded_keys and [props(o) for o in objs] == threaded_props


def in_window(tmp_path, *args: str) -> dict:
    """Run cancel_window.py in Blender's GUI under Xvfb (the Debian Blender 4.3 stage); skip where there is no
    Blender executable or no xvfb-run."""
    blender, xvfb = bpy.app.binary_path, shutil.which("xvfb-run")
    if not blender or not os.path.basename(blender).startswith("blender") or not xvfb:
        pytest.skip("needs Blender's own executable and xvfb-run (the Debian Blender 4.3 stage)")
    out = tmp_path / "cancel.json"
    run = subprocess.run([xvfb, "-a", "-s", "-screen 0 1280x800x24", blender, "--enable-event-simulate",
                          "--python", str(Path(__file__).with_name("cancel_window.py")), "--", str(out), *args],
                         capture_output=True, text=True, timeout=300)
    assert out.exists(), run.stdout[-2000:] + run.stderr[-2000:]
    got = json.loads(out.read_text())
    assert "error" not in got, got
    assert got["invoke"] == ["RUNNING_MODAL"]
    return got


def test_esc_in_blenders_window_cancels_a_running_spring_bake(keyanim, tmp_path):
    """The bake invoked in the window, Esc pressed through event_simulate while it computes."""
    got = in_window(tmp_path)
    assert got["computing_at_esc"], got          # the Esc arrived during the computation
    assert got["ended"] and got["unchanged"] and got["seconds_to_stop"] < 5.0, got   # measured 1.1 s (2-core VM)


def test_a_spring_bake_left_to_run_in_blenders_window_writes_its_keys(keyanim, tmp_path):
    got = in_window(tmp_path, "finish")
    assert got["ended"] and not got["unchanged"], got
    assert got["keys"][0] > 3 and "spring follow-through" in got["report"], got


def test_esc_in_blenders_window_cancels_a_running_rigid_bake(keyanim, tmp_path):
    """Six bricks resting on a floor box over 3,000 frames (minutes of contacts): invoke returns once Blender has
    sampled the floor's 3,001 frames, Esc pressed while the thread integrates stops it with nothing changed."""
    got = in_window(tmp_path, "rigid")
    assert got["computing_at_esc"] and got["progress_at_esc"][0] < got["progress_at_esc"][1], got
    assert got["progress_at_esc"][0] > 3001, got                  # past the floor's frames when the window took Esc
    assert got["ended"] and got["unchanged"] and got["seconds_to_stop"] < 5.0, got   # 0.6-1.6 s (4.3, 5.2.2)


def test_a_rigid_bake_left_to_run_in_blenders_window_writes_its_keys(keyanim, tmp_path):
    got = in_window(tmp_path, "rigid", "finish")
    assert got["ended"] and not got["unchanged"], got
    assert len(got["keys"]) == 7 and min(got["keys"]) >= 2 and "baked 1 rigid bodies" in got["report"], got


def test_esc_in_blenders_window_cancels_a_running_jointed_bake(keyanim, tmp_path):
    """A hinged rod over 4,000 frames: invoke returns once the thread has sampled the base's 4,001 frames (the main
    thread waiting), Esc pressed during the 64,000 jointed steps stops them with nothing changed."""
    got = in_window(tmp_path, "rigid", "jointed")
    assert got["computing_at_esc"] and 4001 < got["progress_at_esc"][0] < got["progress_at_esc"][1], got
    assert got["ended"] and got["unchanged"] and got["seconds_to_stop"] < 5.0, got   # 1.2-1.3 s (4.3, 5.2.2)

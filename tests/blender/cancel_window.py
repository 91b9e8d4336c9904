"""Run by test_cancel in Blender's GUI (under Xvfb, --enable-event-simulate): invoke a long spring bake in the
window, press Esc through window.event_simulate while it computes, and write what happened as JSON to the path
after `--`: the invoke result, whether the bake was still computing at the Esc, whether it ended, and whether the
file's fingerprint is unchanged. With `finish` after the path: a short bake left to end, and its keys counted.
With `rigid`: a rigid-body bake instead, bricks resting on a floor box named as a collider (Blender samples the
floor's frames while the main thread waits, then the contacts are integrated in the thread; minutes for 6 bricks
over 3,000 frames, a few seconds for one over 12). With `rigid jointed`: a rod hinged to a still base over 4,000
frames (the base's frames sampled in the thread while the main thread waits, then 64,000 jointed steps)."""

from __future__ import annotations

import json
import math
import sys
import time

import addon_utils
import bpy

MODULE = "bl_ext.user_default.keyanim"
ARGS = sys.argv[sys.argv.index("--") + 1:]
OUT, FINISH, RIGID, JOINTED = ARGS[0], "finish" in ARGS[1:], "rigid" in ARGS[1:], "jointed" in ARGS[1:]
FRAMES, EVERY = (200, 50) if FINISH else (100_000, 500)  # guard.FRAME_BUDGET keyed every 500: minutes of computing
BRICKS, RIGID_FRAMES = (1, 12) if FINISH else (6, 3000)
KEYED = ["Swing"]
state: dict = {}


def package(name: str):
    return sys.modules[f"{MODULE}.{name}"]


def finish(**result) -> None:
    state.update(result)
    with open(OUT, "w") as f:
        json.dump({k: v for k, v in state.items() if k != "before"}, f)
    bpy.ops.wm.quit_blender()


def box(name: str, size: tuple, z: float) -> bpy.types.Object:
    """A closed box mesh of edge lengths `size` centred at height z."""
    half = [s / 2 for s in size]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([(x * half[0], y * half[1], k * half[2]) for x in (-1, 1) for y in (-1, 1) for k in (-1, 1)],
                     [], [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
    obj = bpy.data.objects.new(name, mesh)
    obj.location.z = z
    bpy.context.scene.collection.objects.link(obj)
    return obj


def invoke_jointed() -> list:
    """A 1 m rod hinged about y at the origin to a base box, tilted 0.6 rad, baked over 4,000 frames."""
    base = box("Base", (0.3, 0.3, 0.1), 0.05)
    rod = box("Rod", (0.1, 0.1, 1.0), -0.5 * math.cos(0.6))
    rod.location.x, rod.rotation_euler.y = -0.5 * math.sin(0.6), 0.6
    bpy.context.view_layer.update()
    bpy.ops.keyanim.add_joint(object=rod.name, target=base.name, kind="HINGE", axis="Y", use_pivot=True,
                              pivot=(0.0, 0.0, 0.0))
    KEYED[:] = [o.name for o in bpy.data.objects if o.type == "EMPTY"]
    state["before"] = package("keyanim_addon.blender.guard").fingerprint()
    return bpy.ops.keyanim.bake_rigid_body("INVOKE_DEFAULT", object=rod.name, frame_start=1, frame_end=4000,
                                           density=500.0)


def invoke_rigid() -> list:
    """Bricks 2 cm above a floor box, baked as rigid bodies colliding with it: the invoke result."""
    if JOINTED:
        return invoke_jointed()
    floor = box("Floor", (8.0, 8.0, 0.2), -0.1)
    bricks = [box(f"Brick{k}", (0.4, 0.2, 0.1), 0.07) for k in range(BRICKS)]
    for k, brick in enumerate(bricks):
        brick.location.x = 0.6 * k - 1.5
        brick.rotation_euler.z = 0.3 * k
    KEYED[:] = [b.name for b in bricks]
    bpy.context.view_layer.update()
    state["before"] = package("keyanim_addon.blender.guard").fingerprint()
    return bpy.ops.keyanim.bake_rigid_body("INVOKE_DEFAULT", object=bricks[0].name,
                                           objects=[{"name": b.name} for b in bricks[1:]], frame_start=1,
                                           frame_end=RIGID_FRAMES, colliders=[{"name": floor.name}])


def start() -> None:
    addon_utils.enable(MODULE, default_set=True)
    window = bpy.context.window_manager.windows[0]
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    if RIGID:
        began = time.perf_counter()
        with bpy.context.temp_override(window=window, area=area, region=region):
            state["invoke"] = sorted(invoke_rigid())
        state["invoke_seconds"] = time.perf_counter() - began   # the floor's frames sampled, the main thread waiting
        state["waits"] = 0
        bpy.app.timers.register(check if FINISH else press_esc, first_interval=0.2)
        return
    obj = bpy.data.objects.new("Swing", None)
    bpy.context.scene.collection.objects.link(obj)
    for frame, x in [(f, float(f // EVERY % 3)) for f in range(1, FRAMES, EVERY)] + [(FRAMES, 0.0)]:
        obj.location.x = x
        obj.keyframe_insert("location", index=0, frame=frame)
    state["before"] = package("keyanim_addon.blender.guard").fingerprint()
    with bpy.context.temp_override(window=window, area=area, region=region):
        state["invoke"] = sorted(bpy.ops.keyanim.bake_spring("INVOKE_DEFAULT", object=obj.name, frame_start=1,
                                                             frame_end=FRAMES))
    state["waits"] = 0
    bpy.app.timers.register(check if FINISH else press_esc, first_interval=0.2)


def press_esc() -> None:
    job = package("operators.modal").Job.current
    state["computing_at_esc"] = job is not None and job.running()
    state["progress_at_esc"] = [job.done, job.total] if job is not None else None
    window = bpy.context.window_manager.windows[0]
    window.event_simulate("ESC", "PRESS")
    window.event_simulate("ESC", "RELEASE")
    state["esc_at"] = time.perf_counter()
    bpy.app.timers.register(check, first_interval=0.2)


def check():
    if package("operators.modal").Job.current is not None and state["waits"] < 600:
        state["waits"] += 1
        return 0.1
    unchanged = package("keyanim_addon.blender.guard").fingerprint() == state["before"]
    fcurves = package("keyanim_addon.blender.compat").fcurves
    keys = [len(fc.keyframe_points) for name in KEYED for fc in fcurves(bpy.data.objects[name])]
    finish(ended=package("operators.modal").Job.current is None, unchanged=unchanged, keys=keys,
           seconds_to_stop=time.perf_counter() - state.get("esc_at", 0.0),
           report=bpy.context.scene.keyanim.last_report)
    return None


def guarded(fn):
    def run(*args):
        try:
            return fn(*args)
        except Exception as exc:   # written out so that the test shows it, and Blender quits
            finish(error=f"{type(exc).__name__}: {exc}")
            return None
    return run


start, press_esc, check = guarded(start), guarded(press_esc), guarded(check)
bpy.app.timers.register(start, first_interval=1.0)

"""Kinegraphs on 1,000 F-curves x 100 keys against Blender's own interpolation setting, and playback cost.

    python benchmarks/bench_kinegraph.py [--curves 1000] [--keys 100] [--repeat 3]

Apply: KeyAnim's operator on every key segment, from a Graph Editor with every key selected (one call),
against Blender's own `graph.interpolation_type(type='QUAD')` + `graph.easing_type(type='EASE_IN_OUT')`
in the same editor, and against setting `interpolation`/`easing` of every key in bulk from Python
(`foreach_set` + `fcurve.update()`). Playback: `scene.frame_set` over 100 frames with the keys each
method wrote, against the plain Bézier keys before either (ratio should be about 1). Each time is the
median over alternating rounds of a few calls of each (timing.py), each ratio the median of the rounds'
ratios, and every timed call starts from the keys it needs (plain Bézier, or the kinegraph to remove),
put back untimed; one run prints all. Needs the bpy wheel (a window whose area can become a Graph Editor).

Per scene size (--scene-sizes, and --shared-sizes with every object in one action, a slot each): one call on one
F-curve of one object against Blender's floor for any key edit through an operator; each operator's `execute`
timed in place, back to back (after Blender's per-call update, as a script calls it) and after the same pause
before every call at every size (PAUSE: what the target is on), beside a numpy-only control in the same place and
the same `execute` repeated directly with no update between (warm: the work alone).

    python benchmarks/bench_kinegraph.py --baseline /tmp/old/keyanim_old

also times an older copy of the extension (e.g. `git archive HEAD~3 keyanim_addon operators __init__.py`
unpacked into a directory), registered in turn with the checkout's in the same process, in alternating
rounds, and prints the speed-up.
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics
import sys
import time
from contextlib import contextmanager
from typing import Callable, Iterator, Optional

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(ROOT))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from timing import collapsed_output, compared_times, median_time, paired_times, summary  # noqa: E402

PKG = os.path.basename(ROOT)
compat = importlib.import_module(f"{PKG}.keyanim_addon.blender.compat")
kstack = importlib.import_module(f"{PKG}.keyanim_addon.blender.kinegraph")
ops_kg = importlib.import_module(f"{PKG}.operators.kinegraph")


def implementation(directory: str) -> tuple:
    """(kinegraph_stack, operators.kinegraph) of the extension package in `directory`."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(directory)))
    pkg = os.path.basename(os.path.abspath(directory))
    return (importlib.import_module(f"{pkg}.keyanim_addon.blender.kinegraph"),
            importlib.import_module(f"{pkg}.operators.kinegraph"))


def use(impl: tuple, current: list) -> None:
    """Register `impl` in place of the implementation registered now (same operator and property names)."""
    for module in reversed(current):
        module.unregister()
    current[:] = impl
    for module in impl:
        module.register()


def scene(n_curves: int, n_keys: int) -> tuple[bpy.types.Object, list]:
    """An empty with n_curves animated custom properties, n_keys AUTO_CLAMPED Bézier keys each, uneven spacing."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    rng = np.random.default_rng(3)
    obj = bpy.data.objects.new("Bench", None)
    bpy.context.scene.collection.objects.link(obj)
    for i in range(n_curves):
        obj[f"p{i}"] = 0.0
    compat.ensure_action(obj)
    curves = []
    for i in range(n_curves):
        fc = compat.ensure_fcurve(obj, f'["p{i}"]', 0)
        frames = 1.0 + np.cumsum(rng.integers(2, 6, n_keys)).astype(np.float64)
        values = rng.normal(size=n_keys)
        fc.keyframe_points.add(n_keys)
        fc.keyframe_points.foreach_set("co", np.stack([frames, values], 1).ravel().astype(np.float32))
        fc.update()
        curves.append(fc)
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, int(frames[-1])
    return obj, curves


def graph_editor() -> dict:
    """Context override for a Graph Editor showing the benchmark object's F-curves."""
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type in ("DOPESHEET_EDITOR", "GRAPH_EDITOR"))
    area.type = "GRAPH_EDITOR"
    return dict(window=window, area=area, region=next(r for r in area.regions if r.type == "WINDOW"))


def blender_operator(editor: dict) -> None:
    """Blender's own Graph Editor operators: every selected key QUAD, EASE_IN_OUT."""
    with bpy.context.temp_override(**editor):
        assert bpy.ops.graph.interpolation_type(type="QUAD") == {"FINISHED"}
        assert bpy.ops.graph.easing_type(type="EASE_IN_OUT") == {"FINISHED"}


def native_quad(curves: list) -> None:
    """Blender's data API: every key QUAD, EASE_IN_OUT, in bulk."""
    enum = bpy.types.Keyframe.bl_rna.properties
    quad = enum["interpolation"].enum_items["QUAD"].value
    ease = enum["easing"].enum_items["EASE_IN_OUT"].value
    for fc in curves:
        n = len(fc.keyframe_points)
        fc.keyframe_points.foreach_set("interpolation", np.full(n, quad, dtype=np.int32))
        fc.keyframe_points.foreach_set("easing", np.full(n, ease, dtype=np.int32))
        fc.update()


def native_bezier(curves: list) -> None:
    """Back to the plain Bézier keys of scene(), every key selected (undo the native variants)."""
    enum = bpy.types.Keyframe.bl_rna.properties
    bez = enum["interpolation"].enum_items["BEZIER"].value
    auto = enum["easing"].enum_items["AUTO"].value
    for fc in curves:
        n = len(fc.keyframe_points)
        fc.keyframe_points.foreach_set("interpolation", np.full(n, bez, dtype=np.int32))
        fc.keyframe_points.foreach_set("easing", np.full(n, auto, dtype=np.int32))
        fc.update()
    select_all(curves)


def select_all(curves: list) -> None:
    for fc in curves:
        fc.keyframe_points.foreach_set("select_control_point", np.ones(len(fc.keyframe_points), dtype=bool))


def keyanim(editor: dict, **kw) -> None:
    with bpy.context.temp_override(**editor):
        assert bpy.ops.keyanim.apply_kinegraph(**kw) == {"FINISHED"}


def keyanim_remove(editor: dict) -> None:
    with bpy.context.temp_override(**editor):
        assert bpy.ops.keyanim.remove_kinegraph() == {"FINISHED"}


def playback(frames: int) -> None:
    """frame_set over `frames` frames (depsgraph evaluates every F-curve)."""
    sc = bpy.context.scene
    for f in range(1, frames + 1):
        sc.frame_set(f)


VARIANTS = (
    ("ease in+out QUADRATIC (native QUAD keys)", dict(kind="EASE_IN_OUT", shape="QUADRATIC")),
    ("spline, AUTO slopes (Bézier keys)", dict(kind="SPLINE", slopes="AUTO")),
    ("ease durations 1+1 frames (3 Bézier pieces/segment)", dict(kind="EASE_IN_OUT", shape="DURATION",
                                                                 ease_in_frames=1.0, ease_out_frames=1.0)),
)


class Keys:
    """What the F-curves hold now ("plain", "operator", "native" or a variant's label, written by which
    implementation), and the untimed setups that bring them to what a timed call must start from."""

    def __init__(self, editor: dict, curves: list, impls: dict, current: list) -> None:
        self.editor, self.curves, self.impls, self.current = editor, curves, impls, current
        self.state, self.writer, self.registered = "plain", "", ""

    def register(self, tag: str) -> None:
        if tag != self.registered:
            use(self.impls[tag], self.current)
            self.registered = tag

    def to(self, state: str, tag: str = "") -> None:
        """Bring the keys to `state` (a variant applied by implementation `tag`), registering `tag`."""
        if (state, tag) != (self.state, self.writer if state != "plain" else tag):
            if self.state in ("operator", "native"):
                native_bezier(self.curves)
            elif self.state != "plain":
                self.register(self.writer)
                keyanim_remove(self.editor)
                select_all(self.curves)
            self.state = "plain"
            self.register(tag)
            if state == "operator":
                blender_operator(self.editor)
            elif state != "plain":
                keyanim(self.editor, **dict(VARIANTS)[state])
            self.state, self.writer = state, tag
        self.register(tag)

    def setup(self, state: str, tag: str = "") -> Callable[[], None]:
        return lambda: self.to(state, tag)

    def step(self, fn: Callable[[], None], state: str, tag: str = "") -> Callable[[], None]:
        """fn, noting the keys it leaves (`state`, written by `tag`)."""
        def run() -> None:
            fn()
            self.state, self.writer = state, tag
        return run


def animated_empties(count: int, start: int = 0, action: Optional[bpy.types.Action] = None) -> list:
    """Empties start .. count - 1, each with 4 location keys on each axis (written in bulk); an action each, or
    all in `action` with a slot each (4.4+: one layered action for a crowd)."""
    made = []
    for i in range(start, count):
        obj = bpy.data.objects.new(f"Crowd{i:05d}", None)
        bpy.context.scene.collection.objects.link(obj)
        if action is not None:
            anim_data = obj.animation_data_create()
            anim_data.action = action
            anim_data.action_slot = action.slots.new(id_type="OBJECT", name=obj.name)
        for axis in range(3):
            fc = compat.ensure_fcurve(obj, "location", axis)
            fc.keyframe_points.add(4)
            fc.keyframe_points.foreach_set("co", np.array([1, 0, 4, i, 7, 2 * i, 10, 0], np.float32))
            fc.update()
        made.append(obj)
    return made


def write_keys_back(operator: bpy.types.Operator) -> set[str]:
    """The floor's work: look the object up by name, write its first F-curve's keys back as they are (bulk)."""
    fc = compat.fcurves(bpy.data.objects[(operator.object, None)])[0]  # a local object by name, as ours look it up
    co = np.empty(2 * len(fc.keyframe_points), np.float32)
    fc.keyframe_points.foreach_get("co", co)
    fc.keyframe_points.foreach_set("co", co)
    fc.update()
    operator.report({"INFO"}, f"keys of {operator.object} written")
    return {"FINISHED"}


class BENCH_OT_write_keys(bpy.types.Operator):
    """Blender's floor for a key edit through an operator: write one F-curve's keys back as they are (bulk), in
    an operator called the way keyanim's are (bpy.ops, so the view-layer update after it comes too)."""

    bl_idname = "keyanim_bench.write_keys"
    bl_label = "Write Keys (benchmark floor)"
    bl_options = {"REGISTER", "UNDO"}

    object: bpy.props.StringProperty()

    def execute(self, context: bpy.types.Context) -> set[str]:
        return write_keys_back(self)


CONTROL_RECIPE = dict(kind="EASE_IN_OUT", shape="QUADRATIC", slopes="EXPLICIT", slope_start=0.0, slope_end=0.0,
                      tension=0.0, ease_in_frames=0.0, ease_out_frames=0.0, jump_at=0.5, tolerance=1e-4,
                      frame_start=-kstack.WHOLE_RANGE, frame_end=kstack.WHOLE_RANGE, mute=False, sketch=[])
_control_keys: list = []


class BENCH_OT_control(bpy.types.Operator):
    """A control for the own work: the floor, then the composition apply_kinegraph computes (kinegraph.compose, numpy
    only) on keys read once beforehand, so no data of the file is touched. Beyond the floor it does the same kind of
    work as ours in any scene; how it grows with the scene back to back is how much longer the process was away
    from that work before it (Blender's update of the previous call: PAUSE's note), not work."""

    bl_idname = "keyanim_bench.control"
    bl_label = "Compose Keys (benchmark control)"
    bl_options = {"REGISTER", "UNDO"}

    object: bpy.props.StringProperty()

    def execute(self, context: bpy.types.Context) -> set[str]:
        result = write_keys_back(self)
        kstack.compose(_control_keys[0], [CONTROL_RECIPE])
        return result


PAUSE = 0.04
"""Seconds slept (untimed) before every timed call of the paused tables, at every scene size. Any code runs slower
the longer the process was away from it, whatever the scene: at 100 objects, apply's own work in place (beyond the
floor's) read 1.08 ms back to back, 1.20 ms after a 5 ms sleep before each call, 1.29 after 35 ms, 1.28 after
70 ms (a 35 ms busy-wait the same), and at 10,000 objects, where Blender's update before each call takes 30-36 ms,
1.24 ms back to back and 1.27 after 35 ms (bpy 5.0.1, load 2, 12 rounds). So back to back, the own work grows with
the length of Blender's update before it, not with what the call touches; after the same pause everywhere, the
state a call starts from is the same at every size and only what grows with the scene is left."""


def paused(setup: Optional[Callable[[], object]] = None) -> Callable[[], None]:
    """The untimed step before each call of the paused tables: PAUSE seconds asleep, and if there is a `setup`, it
    and PAUSE asleep again. A setup's own call (apply before a timed remove, remove before a timed apply) is an
    `execute` too, which execute_times records with the timed ones: without the first pause, half of the paused
    tables' samples followed the previous call at once (at 100 objects remove's own work read 0.19 ms paused in one
    run, against 0.31-0.34 in three others, and the growth 2.05)."""
    def run() -> None:
        time.sleep(PAUSE)
        if setup is not None:
            setup()
            time.sleep(PAUSE)
    return run


class OperatorStub:
    """Stands in for a registered operator's instance (its properties as given, else their defaults; `report`; the
    methods of its class), so that its `execute` can be called directly, many times in a row, with no `bpy.ops`
    call and so no view-layer update between: the call's work with the CPU's caches holding it."""

    def __init__(self, cls: type, op, **given) -> None:
        self._cls, self.reports = cls, []
        for prop in op.get_rna_type().properties:
            name = prop.identifier
            if name != "rna_type":
                setattr(self, name, given.get(name, [] if prop.type == "COLLECTION" else prop.default))
        self.properties = type("Set", (), {"is_property_set": staticmethod(lambda name: name in given)})()
        self.options = type("Options", (), {"is_repeat": False})()

    def report(self, level: set, text: str) -> None:
        self.reports.append((level, text))

    def __getattr__(self, name: str):
        attr = getattr(self._cls, name)
        return attr.__get__(self) if callable(attr) and hasattr(attr, "__get__") else attr


def warm_times(name: str, rounds: int = 40) -> tuple[float, float, float]:
    """Fastest seconds of apply_kinegraph's, remove_kinegraph's and the floor's `execute` on `name`'s location[0],
    called directly in turn (OperatorStub), round after round: the work with nothing in its way (the other
    engineers' processes only add to a time, so the fastest round is the work; the median rose 2x at load 4).
    Anything in them that walks the file grows here as it would anywhere (the name look-up both do: 2 us at 100
    objects, 0.14 ms at 10,000)."""
    kw = dict(object=name, data_path="location", index=0)
    calls = ((ops_kg.KEYANIM_OT_apply_kinegraph, bpy.ops.keyanim.apply_kinegraph, dict(kind="EASE_IN_OUT", **kw)),
             (ops_kg.KEYANIM_OT_remove_kinegraph, bpy.ops.keyanim.remove_kinegraph, kw),
             (BENCH_OT_write_keys, bpy.ops.keyanim_bench.write_keys, dict(object=name)))
    stubs = [(cls, OperatorStub(cls, op, **given)) for cls, op, given in calls]
    times: list[list[float]] = [[], [], []]
    for i in range(rounds + 1):
        for k, (cls, stub) in enumerate(stubs):
            started = time.perf_counter()
            result = cls.execute(stub, bpy.context)
            elapsed = time.perf_counter() - started
            if result != {"FINISHED"}:
                raise RuntimeError(f"{cls.__name__}: {stub.reports}")
            if i:
                times[k].append(elapsed)
    return tuple(min(t) for t in times)


@contextmanager
def execute_times(classes: list) -> Iterator[dict[str, list[float]]]:
    """Record the wall time of every `execute` of these registered operator classes (Blender looks the method up
    on the class at each call), by class name: the operator's own work, without the view-layer updates bpy.ops
    runs around it."""
    times: dict[str, list[float]] = {cls.__name__: [] for cls in classes}
    originals = {cls: cls.execute for cls in classes}

    def timed(cls, original):
        def execute(self, context):
            started = time.perf_counter()
            try:
                return original(self, context)
            finally:
                times[cls.__name__].append(time.perf_counter() - started)
        return execute

    for cls, original in originals.items():
        cls.execute = timed(cls, original)
    try:
        yield times
    finally:
        for cls, original in originals.items():
            cls.execute = original


def scene_sizes(sizes: list[int], repeat: int, shared: bool = False) -> list[tuple]:
    """Per scene size (animated objects): one apply_kinegraph and one remove_kinegraph call on one F-curve of
    one object, against Blender's floor for any key edit through an operator in that scene (BENCH_OT_write_keys),
    in alternating rounds, with a control (BENCH_OT_control: the floor plus bpy-free work), back to back and again
    with PAUSE slept before every call; the share of guard.snapshot (the rollback's inventory of @guard.atomic)
    alone; and each execute repeated directly (warm_times).
    `shared`: every object in one action, a slot each (so the action grows with the scene)."""
    guard = importlib.import_module(f"{PKG}.keyanim_addon.blender.guard")
    keys = importlib.import_module(f"{PKG}.keyanim_addon.blender.keys")
    bpy.utils.register_class(BENCH_OT_write_keys)
    bpy.utils.register_class(BENCH_OT_control)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    action = bpy.data.actions.new("Crowd") if shared else None
    crowd: list = []
    rows = []
    for n in sizes:
        crowd += animated_empties(n, len(crowd), action)
        bpy.context.view_layer.update()
        obj = crowd[n // 2]
        on = [False]

        def apply() -> None:
            assert bpy.ops.keyanim.apply_kinegraph(object=obj.name, data_path="location", index=0,
                                                   kind="EASE_IN_OUT") == {"FINISHED"}
            on[0] = True

        def remove() -> None:
            assert bpy.ops.keyanim.remove_kinegraph(object=obj.name, data_path="location", index=0) == {"FINISHED"}
            on[0] = False

        _control_keys[:] = [keys.read_keys_raw(compat.fcurves(obj)[0])]
        classes = [ops_kg.KEYANIM_OT_apply_kinegraph, ops_kg.KEYANIM_OT_remove_kinegraph, BENCH_OT_write_keys,
                   BENCH_OT_control]
        cases = {"apply": apply, "remove": remove, "control": lambda: bpy.ops.keyanim_bench.control(object=obj.name)}
        floor = lambda: bpy.ops.keyanim_bench.write_keys(object=obj.name)  # noqa: E731
        setups = {"apply": lambda: on[0] and remove(), "remove": lambda: on[0] or apply()}
        with execute_times(classes) as inside:
            pairs = compared_times(cases, floor, repeat, block=5, setups=setups)
        own = tuple(statistics.median(inside[cls.__name__]) for cls in classes)
        with execute_times(classes) as inside:
            compared_times(cases, floor, repeat, block=5, setups={name: paused(setups.get(name)) for name in cases},
                           setup_ref=paused())
        own_paused = tuple(statistics.median(inside[cls.__name__]) for cls in classes)
        snap = median_time(guard.snapshot, 3) if hasattr(guard, "snapshot") else 0.0
        with collapsed_output():
            warm = warm_times(obj.name)
        rows.append((n, pairs["apply"], pairs["remove"], snap, own, warm, own_paused))
    bpy.utils.unregister_class(BENCH_OT_control)
    bpy.utils.unregister_class(BENCH_OT_write_keys)
    return rows


def print_scene_sizes(rows: list[tuple], shared: bool = False) -> None:
    """The scene-size table: ms per call, Blender's floor, ours beyond it, and how that grows."""
    how = "all in one action, a slot each" if shared else "an action each"
    print(f"\none call on one F-curve in a scene of N animated objects (3 F-curves x 4 keys each, {how}), ms; "
          f"floor = Blender's cost of a key edit through an operator there (keys written back by a bpy.ops call, "
          f"with the view-layer update after it)")
    print(f"{'objects':>8s} {'floor':>8s} {'apply':>8s} {'remove':>8s} {'apply-floor':>12s} {'remove-floor':>13s} "
          f"{'of it guard.snapshot':>21s}")
    for n, ap, rm, snap, *_ in rows:
        print(f"{n:8d} {ap.theirs * 1e3:8.2f} {ap.ours * 1e3:8.2f} {rm.ours * 1e3:8.2f} "
              f"{(ap.ours - ap.theirs) * 1e3:12.2f} {(rm.ours - rm.theirs) * 1e3:13.2f} {snap * 1e3:21.2f}")
    for k, when in ((4, "back to back"), (6, f"after {PAUSE * 1e3:.0f} ms asleep before every call, at every size")):
        print(f"\nthe same calls inside the operator (execute: our own work, the floor operator's too; medians, ms), "
              f"{when}; both look the object up by name (Blender's linear search)")
        print(f"{'objects':>8s} {'floor':>8s} {'apply':>8s} {'remove':>8s} {'apply-floor':>12s} {'remove-floor':>13s} "
              f"{'control-floor':>14s}")
        for row in rows:
            ap, rm, fl, co = row[k]
            print(f"{row[0]:8d} {fl * 1e3:8.3f} {ap * 1e3:8.3f} {rm * 1e3:8.3f} {(ap - fl) * 1e3:12.3f} "
                  f"{(rm - fl) * 1e3:13.3f} {(co - fl) * 1e3:14.3f}")
    print("control = the floor plus apply's composition of the same keys read beforehand (numpy only, touches no "
          "data). Back to back, every call follows Blender's update of the previous one (0.1 ms at 100 objects, "
          "30-36 ms at 10,000), and any code runs slower the longer the process was away from it (PAUSE's note): "
          "the control grows as ours does; after the same pause everywhere, neither grows")
    print("\nthe same execute called directly, round after round, with no bpy.ops call between (warm: the work itself; "
          "fastest of 40 rounds, ms)")
    print(f"{'objects':>8s} {'floor':>8s} {'apply':>8s} {'remove':>8s} {'apply-floor':>12s} {'remove-floor':>13s}")
    for n, *_, (ap, rm, fl), _ in rows:
        print(f"{n:8d} {fl * 1e3:8.3f} {ap * 1e3:8.3f} {rm * 1e3:8.3f} {(ap - fl) * 1e3:12.3f} {(rm - fl) * 1e3:13.3f}")
    print("no KeyAnim step walks bpy.data or the scene on success but Blender's search for the object's name (the "
          "floor's too): the rollback's inventory is one fresh session_uid (bpy.data.temp_data, 4.3.2 included); "
          "only a cancelled call walks bpy.data to remove what it created; these explicit calls name their object, "
          "so no action users are looked up (selected keys: the active object, then the selected ones if it does "
          "not play them all, else Blender's cache of a slot's users; 4.3 walks bpy.data then); in one action with "
          "a slot per object the slot is looked up once, by Blender's search over the slots, as the floor does")


def scene_summaries(rows: list[tuple], how: str) -> None:
    """The summary lines of one scene-size table (`how` names the scene's kind)."""
    first, last = rows[0], rows[-1]
    sizes = f"{last[0]:,} / {first[0]:,} objects{how}"

    def own_growth(k: int, cases: tuple = (0, 1), base: Optional[tuple] = None) -> float:
        """The largest growth of `cases` (execute beyond the floor's) in row field k, last size against `base`."""
        base = base or first[k]
        return max((last[k][c] - last[k][2]) / max(base[c] - base[2], 1e-6) for c in cases)

    own = own_growth(6)
    summary("kinegraph", f"one call's own work (execute beyond the floor's, {PAUSE * 1e3:.0f} ms pause before every "
            f"call), {sizes}", "<= 1.5", own, own <= 1.5)
    summary("kinegraph", f"the control's work in the same place (numpy only, no data, same pause), {sizes}",
            "none (about 1)", own_growth(6, (3,)), None)
    summary("kinegraph", f"one call's own work back to back (after Blender's update, no pause), {sizes}",
            "none (the update's length)", own_growth(4), None)
    summary("kinegraph", f"the control's work back to back (numpy only, no data), {sizes}",
            "none (as ours back to back)", own_growth(4, (3,)), None)
    summary("kinegraph", f"one call's own work back to back at {last[0]:,} / paused at {first[0]:,}{how}",
            "none (about 1: the gap, not the scene)", own_growth(4, base=first[6]), None)
    warm = max((last[5][k] - last[5][2]) / max(first[5][k] - first[5][2], 1e-6) for k in (0, 1))
    summary("kinegraph", f"one call's own work, warm (execute repeated directly), {sizes}", "<= 1.5", warm,
            warm <= 1.5)
    growth = max((last[k].ours - last[k].theirs) / max(first[k].ours - first[k].theirs, 1e-4) for k in (1, 2))
    summary("kinegraph", f"one bpy.ops call beyond Blender's floor, {sizes}",
            "none (within the floor's noise at 10,000)", growth, None)
    whole = max(last[k].ratio for k in (1, 2))
    summary("kinegraph", f"one bpy.ops call / Blender's floor's at {last[0]:,} objects{how} (whole calls, the update "
            f"after each included; median of the rounds' ratios)", "none (about 1: the same update)", whole, None)
    raw = max(last[k].ours / first[k].ours for k in (1, 2))
    floor = last[1].theirs / first[1].theirs
    print(f"raw growth of one call {sizes}: {raw:.1f}x; Blender's floor alone (an operator's call and the "
          f"view-layer update bpy.ops runs around it) {floor:.1f}x")
    summary("kinegraph", f"one call raw (Blender's floor included), {sizes}", f"none (floor {floor:.1f}x)", raw, None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--curves", type=int, default=1000)
    parser.add_argument("--keys", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=5, help="alternating rounds of 3 calls of each")
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--baseline", help="directory of an older copy of the extension to time alternately")
    parser.add_argument("--scene-sizes", default="100,1000,10000",
                        help="animated objects of the per-call table, comma-separated ('' skips it)")
    parser.add_argument("--shared-sizes", default=None,
                        help="the same table with every object in one action, a slot each (4.4+; '' skips it; "
                        "default 100,10000; Blender's own update takes 0.5 s per call at 10,000 slots, so --quick "
                        "stops at 1,000 unless given)")
    parser.add_argument("--quick", action="store_true",
                        help="200 F-curves x 50 keys, 3 rounds, 20 playback frames, shared action at 100 and "
                        "1,000 objects (the summary's mode)")
    args = parser.parse_args()
    if args.quick:
        args.curves, args.keys, args.repeat, args.frames = 200, 50, 3, 20
        if args.shared_sizes is None:
            args.shared_sizes = "100,1000"
    if args.shared_sizes is None:
        args.shared_sizes = "100,10000"
    obj, curves = scene(args.curves, args.keys)
    impls = {"": (kstack, ops_kg)}
    if args.baseline:
        impls["baseline "] = implementation(args.baseline)
    current: list = []
    use(impls[""], current)
    select_all(curves)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    editor = graph_editor()
    with bpy.context.temp_override(**editor):
        assert len(bpy.context.editable_fcurves) == len(curves)
    keys = Keys(editor, curves, impls, current)
    applies, setups = {"native": keys.step(lambda: native_quad(curves), "native")}, {"native": keys.setup("plain")}
    for tag in impls:
        for label, kw in VARIANTS:
            applies[tag + label] = keys.step(lambda kw=kw: keyanim(editor, **kw), label, tag)
            setups[tag + label] = keys.setup("plain", tag)
            applies[tag + "remove " + label] = keys.step(lambda: keyanim_remove(editor), "plain", tag)
            setups[tag + "remove " + label] = keys.setup(label, tag)
    current_only = {name: fn for name, fn in applies.items() if not name.startswith("baseline ")}
    pairs = compared_times(current_only, keys.step(lambda: blender_operator(editor), "operator"), args.repeat,
                           setups=setups, setup_ref=keys.setup("plain"))
    speedups = {name: paired_times(applies["baseline " + name], applies[name], args.repeat,
                                   setup=setups["baseline " + name], setup_ref=setups[name])
                for label, _ in VARIANTS for name in (label, "remove " + label)} if args.baseline else {}
    play = lambda: playback(args.frames)  # noqa: E731
    plays = compared_times({"native": play, **{label: play for label, _ in VARIANTS}}, play, args.repeat,
                           setups={"native": keys.setup("operator"),
                                   **{label: keys.setup(label) for label, _ in VARIANTS}},
                           setup_ref=keys.setup("plain"))
    keys.to("plain")
    n = args.curves * args.keys
    print(f"\nKinegraphs on {args.curves} F-curves x {args.keys} keys ({n} keys), Blender {bpy.app.version_string}, "
          f"median of {args.repeat} alternating rounds of 3")
    ref = pairs["native"].theirs
    print(f"{'apply':66s} {'time s':>8s} {'vs Blender':>10s}")
    print(f"{'Blender: graph.interpolation_type QUAD + easing_type':66s} {ref:8.3f} {1.0:10.2f}")
    print(f"{'Blender data API: interpolation+easing foreach_set':66s} {pairs['native'].ours:8.3f} "
          f"{pairs['native'].ratio:10.2f}")
    for label, _ in VARIANTS:
        print(f"{'KeyAnim: ' + label:66s} {pairs[label].ours:8.3f} {pairs[label].ratio:10.2f}")
        print(f"{'KeyAnim: remove (restore original keys)':66s} {pairs['remove ' + label].ours:8.3f} "
              f"{pairs['remove ' + label].ratio:10.2f}")
    if args.baseline:
        print(f"\n{'against the baseline (same process, alternating)':66s} {'baseline':>8s} {'speed-up':>10s}")
        for label, _ in VARIANTS:
            for name in (label, "remove " + label):
                print(f"{'KeyAnim: ' + name:66s} {speedups[name].ours:8.3f} {speedups[name].ratio:10.2f}")
    print(f"\n{'playback, ' + str(args.frames) + ' frames (frame_set)':66s} {'time s':>8s} {'vs Bézier':>10s}")
    print(f"{'plain Bézier keys (AUTO_CLAMPED)':66s} {plays['native'].theirs:8.3f} {1.0:10.2f}")
    print(f"{'Blender QUAD easing':66s} {plays['native'].ours:8.3f} {plays['native'].ratio:10.2f}")
    for label, _ in VARIANTS:
        print(f"{'KeyAnim: ' + label:66s} {plays[label].ours:8.3f} {plays[label].ratio:10.2f}")
    for shared, text in ((False, args.scene_sizes), (True, args.shared_sizes if compat.LAYERED_ACTIONS else "")):
        sizes = [int(n) for n in text.split(",") if n.strip()]
        if sizes:
            rows = scene_sizes(sizes, args.repeat, shared)
            print_scene_sizes(rows, shared)
            scene_summaries(rows, ", one action with a slot per object" if shared else "")
    for module in reversed(current):
        module.unregister()


if __name__ == "__main__":
    main()

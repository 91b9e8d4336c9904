"""Kinegraphs on 1,000 F-curves x 100 keys against Blender's own interpolation setting, and playback cost.

    python benchmarks/bench_kinegraph.py [--curves 1000] [--keys 100] [--repeat 3]

Apply: KeyAnim's operator on every key segment, from a Graph Editor with every key selected (one call),
against Blender's own `graph.interpolation_type(type='QUAD')` + `graph.easing_type(type='EASE_IN_OUT')`
in the same editor, and against setting `interpolation`/`easing` of every key in bulk from Python
(`foreach_set` + `fcurve.update()`). Playback: `scene.frame_set` over 100 frames with the keys each
method wrote, against the plain Bézier keys before either (ratio should be about 1). Minimum of the
repeats; one run prints all. Needs the bpy wheel (a window whose area can become a Graph Editor).

    python benchmarks/bench_kinegraph.py --baseline /tmp/old/keyanim_old

also times an older copy of the extension (e.g. `git archive HEAD~3 keyanim_addon operators __init__.py`
unpacked into a directory), registered in turn with the checkout's in the same process, each repeat
alternating the two, and prints the speed-up.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(ROOT))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

PKG = os.path.basename(ROOT)
compat = importlib.import_module(f"{PKG}.keyanim_addon.blender.compat")
kstack = importlib.import_module(f"{PKG}.keyanim_addon.blender.kinegraph_stack")
ops_kg = importlib.import_module(f"{PKG}.operators.kinegraph")


def implementation(directory: str) -> tuple:
    """(kinegraph_stack, operators.kinegraph) of the extension package in `directory`."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(directory)))
    pkg = os.path.basename(os.path.abspath(directory))
    return (importlib.import_module(f"{pkg}.keyanim_addon.blender.kinegraph_stack"),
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
    """Back to plain Bézier (undo the native variant)."""
    bez = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["BEZIER"].value
    for fc in curves:
        fc.keyframe_points.foreach_set("interpolation", np.full(len(fc.keyframe_points), bez, dtype=np.int32))
        fc.update()


def select_all(curves: list) -> None:
    for fc in curves:
        fc.keyframe_points.foreach_set("select_control_point", np.ones(len(fc.keyframe_points), dtype=bool))


def keyanim(editor: dict, **kw) -> None:
    with bpy.context.temp_override(**editor):
        assert bpy.ops.keyanim.apply_kinegraph(**kw) == {"FINISHED"}


def keyanim_remove(editor: dict) -> None:
    with bpy.context.temp_override(**editor):
        assert bpy.ops.keyanim.remove_kinegraph() == {"FINISHED"}


def timed(fn, *args, **kw) -> float:
    start = time.perf_counter()
    fn(*args, **kw)
    return time.perf_counter() - start


def playback(frames: int) -> float:
    """Wall time of frame_set over `frames` frames (depsgraph evaluates every F-curve)."""
    sc = bpy.context.scene
    start = time.perf_counter()
    for f in range(1, frames + 1):
        sc.frame_set(f)
    return time.perf_counter() - start


VARIANTS = (
    ("ease in+out QUADRATIC (native QUAD keys)", dict(kind="EASE_IN_OUT", shape="QUADRATIC")),
    ("spline, AUTO slopes (Bézier keys)", dict(kind="SPLINE", slopes="AUTO")),
    ("ease durations 1+1 frames (3 Bézier pieces/segment)", dict(kind="EASE_IN_OUT", shape="DURATION",
                                                                 ease_in_frames=1.0, ease_out_frames=1.0)),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--curves", type=int, default=1000)
    parser.add_argument("--keys", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--baseline", help="directory of an older copy of the extension to time alternately")
    args = parser.parse_args()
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
    best = {}

    def keep(name: str, t: float) -> None:
        best[name] = min(best.get(name, math.inf), t)

    for _ in range(args.repeat):
        keep("play plain", playback(args.frames))
        keep("operator", timed(blender_operator, editor))
        keep("play native", playback(args.frames))
        native_bezier(curves)
        keep("native", timed(native_quad, curves))
        native_bezier(curves)
        for tag, impl in impls.items():
            use(impl, current)
            for label, kw in VARIANTS:
                keep(tag + label, timed(keyanim, editor, **kw))
                if not tag:
                    keep("play " + label, playback(args.frames))
                keep(tag + "remove " + label, timed(keyanim_remove, editor))
    n = args.curves * args.keys
    print(f"\nKinegraphs on {args.curves} F-curves x {args.keys} keys ({n} keys), Blender {bpy.app.version_string}, "
          f"min of {args.repeat}")
    ref = best["operator"]
    print(f"{'apply':66s} {'time s':>8s} {'vs Blender':>10s}")
    print(f"{'Blender: graph.interpolation_type QUAD + easing_type':66s} {ref:8.3f} {1.0:10.2f}")
    print(f"{'Blender data API: interpolation+easing foreach_set':66s} {best['native']:8.3f} "
          f"{best['native'] / ref:10.2f}")
    for label, _ in VARIANTS:
        print(f"{'KeyAnim: ' + label:66s} {best[label]:8.3f} {best[label] / ref:10.2f}")
        print(f"{'KeyAnim: remove (restore original keys)':66s} {best['remove ' + label]:8.3f} "
              f"{best['remove ' + label] / ref:10.2f}")
    if args.baseline:
        print(f"\n{'against the baseline (same process, alternating)':66s} {'baseline':>8s} {'speed-up':>10s}")
        for label, _ in VARIANTS:
            for name in (label, "remove " + label):
                print(f"{'KeyAnim: ' + name:66s} {best['baseline ' + name]:8.3f} "
                      f"{best['baseline ' + name] / best[name]:10.2f}")
    print(f"\n{'playback, ' + str(args.frames) + ' frames (frame_set)':66s} {'time s':>8s} {'vs Bézier':>10s}")
    base = best["play plain"]
    print(f"{'plain Bézier keys (AUTO_CLAMPED)':66s} {base:8.3f} {1.0:10.2f}")
    print(f"{'Blender QUAD easing':66s} {best['play native']:8.3f} {best['play native'] / base:10.2f}")
    for label, _ in VARIANTS:
        t = best["play " + label]
        print(f"{'KeyAnim: ' + label:66s} {t:8.3f} {t / base:10.2f}")
    for module in reversed(current):
        module.unregister()


if __name__ == "__main__":
    main()

"""KeyAnim Taper, Twist and Bend against Blender's Simple Deform on a 1,002,001-vertex grid.

    python benchmarks/bench_barr.py [--size 1001] [--repeat 5]

Each deformer and the Simple Deform modifier set up to the same deformation are evaluated on the
same grid (spanning the deform axis) in one run; the table prints the minimum of the repeats and
the ratio KeyAnim / Simple Deform (target <= 1.2), by wall time and by CPU time of all threads
(the CPU ratio is the steadier one on a loaded machine).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import bpy  # noqa: E402

from keyanim_addon.blender import nodes_barr  # noqa: E402

CASES = (
    ("TAPER", "TAPER", "Y", dict(slope=0.5)),
    ("TWIST", "TWIST", "Y", dict(rate=math.pi / 2)),
    ("BEND", "BEND", "X", dict(curvature=math.pi / 4, center=0.0)),
)


def grid(size: int) -> bpy.types.Object:
    """A size x size vertex grid in the XY plane spanning -1..1, lifted a little in Z for bending."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=size - 1, y_subdivisions=size - 1, size=2.0)
    obj = bpy.context.object
    obj.location.z = 0.0
    return obj


def evaluate_time(obj: bpy.types.Object, repeat: int) -> tuple[float, float]:
    """Minimum wall time and minimum CPU time (all threads) of `repeat` evaluations of the modifier stack."""
    wall = cpu = math.inf
    for _ in range(repeat):
        obj.update_tag()
        start, start_cpu = time.perf_counter(), time.process_time()
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        wall = min(wall, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return wall, cpu


def simple_deform(obj: bpy.types.Object, kind: str, params: dict) -> bpy.types.Modifier:
    """Simple Deform along Y over the whole grid (limits 0..1 of -1..1), the same deformation as KeyAnim's."""
    mod = obj.modifiers.new("SD", "SIMPLE_DEFORM")
    mod.deform_method = kind
    mod.limits = (0.0, 1.0)
    if kind == "TAPER":
        mod.deform_axis = "Y"
        mod.factor = params["slope"] * 2.0
    elif kind == "TWIST":
        mod.deform_axis = "Y"
        mod.angle = params["rate"] * 2.0
    else:
        mod.deform_axis = "Z"  # bends along X toward Y, keeping Z: KeyAnim Bend with Axis X
        mod.angle = params["curvature"] * 2.0
    return mod


def interleaved(obj: bpy.types.Object, mods: list[bpy.types.Modifier], repeat: int) -> list[tuple[float, float]]:
    """(wall, CPU) minimum of each modifier alone, measured in turns so that load changes hit all alike."""
    best = [(math.inf, math.inf)] * len(mods)
    for _ in range(repeat):
        for index, mod in enumerate(mods):
            for other in mods:
                other.show_viewport = other is mod
            wall, cpu = evaluate_time(obj, 1)
            best[index] = (min(best[index][0], wall), min(best[index][1], cpu))
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1001, help="grid vertices per side (1001: 1,002,001)")
    parser.add_argument("--repeat", type=int, default=7, help="evaluations per case (min is reported)")
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    opts = parser.parse_args(argv)
    if opts.repeat < 5:
        parser.error("--repeat must be at least 5")
    obj = grid(opts.size)
    print(f"Blender {bpy.app.version_string}, {len(obj.data.vertices):,} vertices, min of {opts.repeat}")
    print(f"{'deformer':<8} {'KeyAnim s':>10} {'Simple Deform s':>16} {'ratio':>7} {'CPU ratio':>10}")
    for name, kind, axis, params in CASES:
        sd = simple_deform(obj, kind, params)
        mod = obj.modifiers.new(name, "NODES")
        mod.node_group = nodes_barr.build_group(kind)
        nodes_barr.set_inputs(mod, axis=axis, lower=-1.0, upper=1.0, **params)
        (t_ka, c_ka), (t_sd, c_sd) = interleaved(obj, [mod, sd], opts.repeat)
        obj.modifiers.remove(mod)
        obj.modifiers.remove(sd)
        print(f"{name:<8} {t_ka:>10.4f} {t_sd:>16.4f} {t_ka / t_sd:>7.2f} {c_ka / c_sd:>10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

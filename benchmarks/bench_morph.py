"""Image morph benchmark: the numpy core and the compositor against Debian's libmorph (xmorph).

Run with `python benchmarks/bench_morph.py [--quick]` (core and libmorph) or with a Python that has bpy
(`.venv/bin/python benchmarks/bench_morph.py --compositor`) to time Blender's render too. Every ratio is the
median over alternating rounds of a few runs of each side (timing.py), at 512x512 and 1920x1080:
- mesh warp / libmorph's bilinear kernel, on two threads and like for like on one (target <= 1);
- the feature morph frame (adaptive field) against its ms target, its field measured against the exact one;
- linear light / file values: a frame of a linear-light sequence (what the command line does: images decoded
  once, the encode fused into the warp) and a single linear-light frame (its decode included), target 1.2;
- the compositor: (render - pass-through floor) / core frame, each render from the scene add_image_morph
  builds, for feature (baked frames, baked maps, field in nodes) and mesh morphs (baked frames, baked maps),
  target 1.5, the files a frame reads freed before each render (a new frame of `blender -a` reads them), and
  the disk per frame; Baked Frames and Baked Warps also print the bake's core and file-write ms per frame.
Inside a Blender executable: `blender -b --factory-startup -P benchmarks/bench_morph.py -- --compositor-only
--size 512 --modes WARPS,FRAMES` (`--size` and `--modes` keep a run short).
Each target's line starts with SUMMARY (benchmarks/summary.py collects them).
"""
from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import importlib.util
import os
import sys
from dataclasses import replace
from pathlib import Path
from typing import Optional

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from keyanim_addon.core.morph import (frames as morph, adaptive as morph_adaptive, lines as morph_lines,
    mesh as morph_mesh, sample as morph_sample)  # noqa: E402
from timing import compared_times, median_time, paired_times, summary  # noqa: E402

KERNELS = ("near_neighbor", "bilinear", "lanczos")
FRAME_TARGETS = {(512, 512, 10): 50.0, (1920, 1080, 20): 300.0}
"""The issue's feature morph frame targets in ms, by (width, height, lines)."""


def load_libmorph() -> Optional[ctypes.CDLL]:
    """xmorph's libmorph (apt-get install libmorph) through ctypes, or None when it is missing."""
    for name in ("libmorph.so.1", ctypes.util.find_library("morph") or ""):
        if not name:
            continue
        try:
            lib = ctypes.CDLL(name)
        except OSError:
            continue
        u8 = ctypes.POINTER(ctypes.c_ubyte)
        f64 = ctypes.POINTER(ctypes.c_double)
        lib.warp_image_versatile.argtypes = ([u8] + [ctypes.c_int] * 5 + [u8] + [ctypes.c_int] * 5
                                             + [f64] * 4 + [ctypes.c_int] * 2)
        lib.warp_image_versatile.restype = None
        lib.mesh_resample_choose_aa_by_name.argtypes = [ctypes.c_char_p]
        return lib
    return None


def libmorph_warp(lib: ctypes.CDLL, image: np.ndarray, source_mesh: np.ndarray,
                  target_mesh: np.ndarray, kernel: str = "bilinear") -> np.ndarray:
    """Two-pass mesh warp of an (H, W, C) uint8 image by libmorph's warp_image_versatile.

    Our meshes are in pixel-corner coordinates (pixel centres at i + 0.5); xmorph puts pixel
    centres at integers, so both meshes shift by half a pixel.
    """
    lib.mesh_resample_choose_aa_by_name(kernel.encode())
    img = np.ascontiguousarray(image, np.uint8)
    h, w, c = img.shape
    out = np.zeros_like(img)
    u8 = ctypes.POINTER(ctypes.c_ubyte)
    f64 = ctypes.POINTER(ctypes.c_double)
    arrays = [np.ascontiguousarray(m[..., k] - 0.5, np.float64)
              for m in (source_mesh, target_mesh) for k in (0, 1)]
    lib.warp_image_versatile(img.ctypes.data_as(u8), w, h, c, w * c, c,
                             out.ctypes.data_as(u8), w, h, c, w * c, c,
                             *[a.ctypes.data_as(f64) for a in arrays],
                             source_mesh.shape[1], source_mesh.shape[0])
    return out


def grid(width: int, height: int, n: int) -> np.ndarray:
    """An n x n regular control mesh over a width x height image."""
    xs, ys = np.meshgrid(np.linspace(0, width, n), np.linspace(0, height, n))
    return np.stack([xs, ys], -1)


def jittered(mesh: np.ndarray, amount: float, seed: int = 0) -> np.ndarray:
    """The mesh with its interior points moved by up to `amount` of the cell size (no folds)."""
    rng = np.random.default_rng(seed)
    out = mesh.copy()
    cell = np.array([mesh[0, 1, 0] - mesh[0, 0, 0], mesh[1, 0, 1] - mesh[0, 0, 1]])
    out[1:-1, 1:-1] += rng.uniform(-amount, amount, out[1:-1, 1:-1].shape) * cell
    return out


def random_lines(width: int, height: int, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n source lines of 5-25 % of the width and their targets moved by about 3 % of the width."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(0.15, 0.85, (n, 2)) * [width, height]
    ang = rng.uniform(0, np.pi, n)
    half = rng.uniform(0.025, 0.125, n) * width
    d = np.stack([np.cos(ang), np.sin(ang)], 1) * half[:, None]
    src = np.concatenate([centre - d, centre + d], 1)
    dst = src + rng.normal(0, 0.03 * width, (n, 4))
    return src, dst


def test_image(width: int, height: int) -> np.ndarray:
    """A smooth RGBA uint8 test picture with some edges."""
    y, x = np.mgrid[0:height, 0:width] / max(width, height)
    rgb = np.stack([0.5 + 0.5 * np.sin(9 * x + 3 * y), 0.5 + 0.5 * np.cos(7 * y - 2 * x),
                    ((x * 8).astype(int) + (y * 8).astype(int)) % 2 * 0.6 + 0.2], -1)
    rgba = np.concatenate([rgb, np.ones_like(rgb[..., :1])], -1)
    return (rgba * 255 + 0.5).astype(np.uint8)


def compositor_calls(width: int, height: int, spec: morph.MorphSpec, mode: str = "MAPS"):
    """(render one compositor frame of the morph, render Blender's pass-through floor, what was baked), or None
    without bpy (or without the node field for mode NODES)."""
    if importlib.util.find_spec("bpy") is None:
        return None
    from keyanim_addon.blender.morph import bench, field
    if mode == "NODES" and not field.available():
        return None
    render, note = bench.render_call(width, height, spec, mode)
    return render, bench.floor_call(width, height), note


def map_disk_bytes(width: int, height: int) -> int:
    """Bytes of one frame's baked maps on disk (both EXR files), or 0 without bpy."""
    if importlib.util.find_spec("bpy") is None:
        return 0
    import tempfile
    from keyanim_addon.blender.morph import nodes
    spec = morph.MorphSpec("DISSOLVE")
    with tempfile.TemporaryDirectory() as tmp:
        (s_xy, t_xy) = morph.source_coords(spec, width, height, 0.0)
        paths = nodes.map_paths(tmp, 1)
        for path, (sx, sy) in zip(paths, (s_xy, t_xy)):
            nodes.write_exr(path, nodes.uv_map(sx, sy, "CLAMP"))
        return sum(os.path.getsize(path) for path in paths)


def frame_disk_bytes(width: int, height: int) -> int:
    """Bytes of one Baked Frames file (RGBA half floats, uncompressed: the same for every picture)."""
    from keyanim_addon.blender.morph import exr
    return len(exr.header(width, height)) + height * (8 + 8 + 8 * width)


def warps_disk_bytes(width: int, height: int) -> int:
    """Bytes of one Baked Warps file (two RGBA half-float passes, uncompressed: the same for every picture)."""
    from keyanim_addon.blender.morph import exr, warps
    names = tuple(name for name, _, _ in exr.layer_channels(warps.LAYER, warps.PASSES))
    return len(exr.header(width, height, names)) + height * (8 + 8 + 2 * len(names) * width)


def field_accuracy(spec: morph.MorphSpec, width: int, height: int) -> str:
    """How far the adaptive field of a spec lies from the exact one, and how much of it is exact."""
    plan = morph_lines.FieldPlan(spec.shape_at(0.5), [spec.source, spec.target], spec.params)
    field = morph_adaptive.AdaptiveField(plan, width, height, 0.5, 0.5, spec.tolerance)
    exact = morph_lines.ExactField(plan, width, 0.5, 0.5)
    error = max(float(np.abs(field.rows(r, min(height, r + 64)) - exact.rows(r, min(height, r + 64))).max())
                for r in range(0, height, 64))          # in bands: the whole 1080p field at once takes 0.5 GB
    return (f"largest position error {error:.5f} px (tolerance {spec.tolerance:.5f}); "
            f"{field.exact_share:.0%} of the pixels computed exactly")


def mesh_rows(lib, sizes: list, grids: tuple, repeat: int) -> None:
    """Mesh warp against libmorph's bilinear kernel: two threads, and the like-for-like one thread."""
    print(f"\n{'mesh warp (core two threads / one thread vs libmorph)':58} {'core ms':>9} {'libmorph ms':>12} {'ratio':>7}")
    for w, h in sizes:
        img8 = test_image(w, h)
        img = img8.astype(np.float32) / 255
        worst = 0.0
        for n in grids:
            src = grid(w, h, n)
            dst = jittered(src, 0.25)
            warp = lambda: morph_mesh.mesh_warp(img, src, dst)        # noqa: E731
            if lib is None:
                print(f"{f'{w}x{h} {n}x{n}':58} {median_time(warp) * 1e3:9.1f} {'-':>12} {'-':>7}")
                continue
            ref = lambda: libmorph_warp(lib, img8, src, dst)          # noqa: E731
            pair = paired_times(warp, ref, repeat)
            threads, morph_sample.THREADS = morph_sample.THREADS, 1
            try:
                one = paired_times(warp, ref, max(repeat, LINEAR_ROUNDS))   # the target's row: steady rounds
            finally:
                morph_sample.THREADS = threads
            worst = max(worst, one.ratio)
            print(f"{f'{w}x{h} {n}x{n}, {threads} threads':58} {pair.ours * 1e3:9.1f} {pair.theirs * 1e3:12.1f} "
                  f"{pair.ratio:7.2f}")
            print(f"{f'{w}x{h} {n}x{n}, one thread (like for like)':58} {one.ours * 1e3:9.1f} "
                  f"{one.theirs * 1e3:12.1f} {one.ratio:7.2f}  (CPU {one.cpu_ratio:.2f})")
        if lib is not None:
            summary("morph", f"mesh warp {w}x{h}, one thread / libmorph bilinear", "<= 1", worst, worst <= 1.0)


def feature_rows(sizes: list, repeat: int, quick: bool = False) -> None:
    """The feature morph frame (adaptive field) against the exact field (not in quick mode) and its ms target."""
    print(f"\n{'feature morph frame (adaptive field; exact field)':58} {'ms':>9} {'exact ms':>12} {'ratio':>7}")
    for w, h in sizes:
        img = test_image(w, h).astype(np.float32) / 255
        for n in (10, 20):
            limit = FRAME_TARGETS.get((w, h, n))
            if limit is None:
                continue
            src, dst = random_lines(w, h, n)
            spec = morph.MorphSpec("FEATURE", src, dst)
            exact = replace(spec, tolerance=0.0)
            frame = lambda: morph.morph_frame(img, img, spec, 0.5, 0.5)         # noqa: E731
            if quick:
                ms = median_time(frame, repeat) * 1e3
                print(f"{f'{w}x{h} {n} lines':58} {ms:9.1f} {'-':>12} {'-':>7}")
            else:
                pair = paired_times(frame, lambda: morph.morph_frame(img, img, exact, 0.5, 0.5), repeat)
                ms = pair.ours * 1e3
                print(f"{f'{w}x{h} {n} lines':58} {ms:9.1f} {pair.theirs * 1e3:12.1f} {pair.ratio:7.2f}")
                print(f"{'  its field, measured':58} {field_accuracy(spec, w, h)}")
            summary("morph", f"feature frame {w}x{h} {n} lines, ms / {limit:g} ms (absolute: load)", "<= 1",
                    ms / limit, ms <= limit)


LINEAR_ROUNDS = 9
"""Alternating rounds the linear-light ratios and the one-thread mesh warp take at least, also in --quick mode:
with 2 the same code read 0.96-1.49 (linear light, load 4.7-4.9; engineering/morph.md) and 0.77-1.02 (the 512²
mesh warp), with 9 or more the ratio moves by a few hundredths."""


def linear_rows(sizes: list, repeat: int) -> None:
    """Linear-light frames (the command line's default) against the same frames in file values, in at least
    LINEAR_ROUNDS alternating rounds."""
    repeat = max(repeat, LINEAR_ROUNDS)
    print(f"\n{'linear light / file values (same frame)':58} {'linear ms':>9} {'file ms':>12} {'ratio':>7}")
    for w, h in sizes:
        img = test_image(w, h).astype(np.float32) / 255
        src, dst = random_lines(w, h, 20)
        mesh = grid(w, h, 8)
        for spec in (morph.MorphSpec("FEATURE", src, dst), morph.MorphSpec("MESH", mesh, jittered(mesh, 0.25))):
            name = f"{w}x{h} {spec.method.lower()}"
            # the command line decodes its images once and morphs the sequence: its next frame (the encode fused)
            # against the same sequence's next frame in file values
            linear = morph.morph_sequence(img, img, spec, 10_000, 4_000, blend_space="LINEAR")
            plain = morph.morph_sequence(img, img, spec, 10_000, 4_000)
            seq = paired_times(lambda: next(linear), lambda: next(plain), repeat)
            one = paired_times(lambda: morph.morph_frame(img, img, spec, 0.5, 0.5, "LINEAR"),
                               lambda: morph.morph_frame(img, img, spec, 0.5, 0.5), repeat)
            pairs = {"sequence": seq, "single": one}
            for key, label in (("sequence", "a frame of a sequence"), ("single", "one frame, decode included")):
                pair = pairs[key]
                print(f"{f'{name}, {label}':58} {pair.ours * 1e3:9.1f} {pair.theirs * 1e3:12.1f} {pair.ratio:7.2f}")
            ratio = pairs["sequence"].ratio
            summary("morph", f"linear-light sequence frame {name} / file values", "<= 1.2", ratio, ratio <= 1.2)
            summary("morph", f"linear-light single frame {name} / file values", "none stated",
                    pairs["single"].ratio, None)


AUTO_MODES = ("WARPS", "WARPS_OPAQUE")
"""The render paths add_image_morph's Auto picks (Baked Warps; the one-Mix group for opaque images): the 1.5
target is stated on them; Baked Frames, baked maps and the field in nodes are options, timed for comparison."""


def compositor_rows(sizes: list, repeat: int, lines: int = 20, modes: tuple = ()) -> None:
    """Blender's render of the morph beyond its pass-through floor, against the core's frame (only `modes` of
    bench.MODES if given)."""
    if importlib.util.find_spec("bpy") is None:
        print("\ncompositor: no bpy in this Python (run it with the bpy wheel or blender -b -P)")
        return
    import bpy
    print(f"\nBlender {bpy.app.version_string}, load average {os.getloadavg()[0]:.2f}")
    print(f"{'compositor render (baked frames / maps / field in nodes)':58} {'render ms':>9} {'floor ms':>12} "
          f"{'core ms':>9} {'(render-floor)/core':>20}")
    for w, h in sizes:
        img = test_image(w, h).astype(np.float32) / 255
        src, dst = random_lines(w, h, lines)
        mesh = grid(w, h, 8)
        feature, mesh_spec = morph.MorphSpec("FEATURE", src, dst), morph.MorphSpec("MESH", mesh, jittered(mesh, 0.25))
        cases = [(f"feature {lines} lines, baked frames", feature, "FRAMES"),
                 ("mesh, baked frames", mesh_spec, "FRAMES"),
                 (f"feature {lines} lines, baked warps", feature, "WARPS"),
                 ("mesh, baked warps", mesh_spec, "WARPS"),
                 (f"feature {lines} lines, baked warps, opaque images", feature, "WARPS_OPAQUE"),
                 ("mesh, baked warps, opaque images", mesh_spec, "WARPS_OPAQUE"),
                 (f"feature {lines} lines, baked maps", feature, "MAPS"),
                 (f"feature {lines} lines, field in nodes", feature, "NODES"),
                 ("mesh, baked maps", mesh_spec, "MAPS")]
        for label, spec, mode in cases:
            if modes and mode not in modes:
                continue
            calls = compositor_calls(w, h, spec, mode)
            if calls is None:
                continue
            render, floor, note = calls
            core = lambda: morph.morph_frame(img, img, spec, 0.5, 0.5)    # noqa: E731 (float images: linear)
            pairs = compared_times({"render": render, "floor": floor}, core, repeat)
            beyond = pairs["render"].ratio - pairs["floor"].ratio
            print(f"{f'{w}x{h} {label}':58} {pairs['render'].ours * 1e3:9.1f} {pairs['floor'].ours * 1e3:12.1f} "
                  f"{pairs['render'].theirs * 1e3:9.1f} {beyond:20.2f}")
            if note:
                print(f"{'  ' + note:58}")
            case = f"compositor {bpy.app.version_string} {w}x{h} {label}, (render - floor) / core"
            if mode in AUTO_MODES:   # the target is on the render of Auto's choice, what users get
                summary("morph", case, "<= 1.5", beyond, beyond <= 1.5)
            else:
                summary("morph", case, "none (an option, not Auto's)", beyond, None)
        disk = map_disk_bytes(w, h)
        if disk:
            print(f"{f'  baked maps on disk per frame ({w}x{h})':58} {disk / 1e6:9.1f} MB")
            print(f"{f'  baked frames on disk per frame ({w}x{h})':58} {frame_disk_bytes(w, h) / 1e6:9.1f} MB")
            print(f"{f'  baked warps on disk per frame ({w}x{h})':58} {warps_disk_bytes(w, h) / 1e6:9.1f} MB")


def main() -> int:
    """Print the tables and the summary lines; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 rounds, 8x8 meshes, no exact-field comparison, "
                        "10 lines in the compositor (benchmarks/summary.py)")
    parser.add_argument("--compositor", action="store_true", help="also time Blender's render (needs bpy)")
    parser.add_argument("--compositor-only", action="store_true", help="only time Blender's render (needs bpy)")
    parser.add_argument("--lines", type=int, default=0, help="line pairs of the compositor's feature morph "
                        "(default 20, 10 with --quick)")
    parser.add_argument("--repeat", type=int, default=5, help="alternating rounds per comparison")
    parser.add_argument("--size", choices=("512", "1080p"), help="only one size (a short run inside Blender)")
    parser.add_argument("--modes", default="", help="only these compositor modes, comma-separated "
                        "(FRAMES, WARPS, WARPS_OPAQUE, MAPS, NODES)")
    args = parser.parse_args(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
    repeat, grids = (2, (8,)) if args.quick else (args.repeat, (8, 16))
    sizes = {"512": [(512, 512)], "1080p": [(1920, 1080)]}.get(args.size, [(512, 512), (1920, 1080)])
    lib = load_libmorph()
    print(f"morph threads {morph_sample.THREADS}, load average {os.getloadavg()[0]:.2f}; ratios = medians over "
          f"{repeat} alternating rounds of 3 runs each (timing.py)")
    if not args.compositor_only:
        mesh_rows(lib, sizes, grids, repeat)
        feature_rows(sizes, repeat, args.quick)
        linear_rows(sizes, repeat)
    if args.compositor or args.compositor_only:
        compositor_rows(sizes, repeat, args.lines or (10 if args.quick else 20),
                        tuple(m.strip().upper() for m in args.modes.split(",") if m.strip()))
    if lib is None:
        print("libmorph not found (apt-get install libmorph): no reference column")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

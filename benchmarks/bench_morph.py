"""Image morph benchmark: the numpy core and the compositor against Debian's libmorph (xmorph).

Run with `python benchmarks/bench_morph.py` (core and libmorph) or with a Python that has bpy
(`.venv/bin/python benchmarks/bench_morph.py --compositor`) to time the compositor too.
Per-frame times are the median of a few runs on the same mesh / lines; ratio = ours / libmorph,
the median over alternating rounds of a few runs of each (see timing.py). The feature morph frame
(adaptive field, the default tolerance) alternates in the same way with the frame of the exact
field, and its field is measured against the exact one pixel by pixel.
"""
from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import importlib.util
import os
import statistics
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
from timing import median_time, paired_times  # noqa: E402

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


def compositor_timer(width: int, height: int, spec: morph.MorphSpec, in_nodes: bool = False):
    """A function rendering one compositor frame of the morph group, or None without bpy."""
    if importlib.util.find_spec("bpy") is None:
        return None
    from keyanim_addon.blender.morph import bench, field
    if in_nodes and not field.available():
        return None
    return bench.benchmark_frame(width, height, spec, in_nodes)


def compositor_seconds(width: int, height: int, spec: morph.MorphSpec,
                       in_nodes: bool = False) -> Optional[float]:
    """The median compositor frame time, None where it cannot run."""
    timer = compositor_timer(width, height, spec, in_nodes)
    if timer is None:
        return None
    return statistics.median(timer() for _ in range(3))


def compositor_ms(width: int, height: int, spec: morph.MorphSpec, in_nodes: bool = False) -> str:
    """The median compositor frame time as a table cell, '-' where it cannot run."""
    seconds = compositor_seconds(width, height, spec, in_nodes)
    return "-" if seconds is None else f"{seconds * 1e3:.1f}"


def field_accuracy(spec: morph.MorphSpec, width: int, height: int) -> str:
    """How far the adaptive field of a spec lies from the exact one, and how much of it is exact."""
    plan = morph_lines.FieldPlan(spec.shape_at(0.5), [spec.source, spec.target], spec.params)
    field = morph_adaptive.AdaptiveField(plan, width, height, 0.5, 0.5, spec.tolerance)
    exact = morph_lines.ExactField(plan, width, 0.5, 0.5)
    error = max(float(np.abs(field.rows(r, min(height, r + 64)) - exact.rows(r, min(height, r + 64))).max())
                for r in range(0, height, 64))          # in bands: the whole 1080p field at once takes 0.5 GB
    return (f"largest position error {error:.5f} px (tolerance {spec.tolerance:.5f}); "
            f"{field.exact_share:.0%} of the pixels computed exactly")


def main() -> int:
    """Print the table; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="512x512 only")
    parser.add_argument("--compositor", action="store_true", help="also time the compositor (needs bpy)")
    args = parser.parse_args()
    lib = load_libmorph()
    sizes = [(512, 512)] if args.quick else [(512, 512), (1920, 1080)]
    print(f"morph threads {morph_sample.THREADS}, load average {os.getloadavg()[0]:.2f}; mesh ratio "
          f"= median of core / libmorph (bilinear kernel) over rounds of 3 runs each, target <= 1; "
          f"feature frame ratio = core / compositor with baked maps (with --compositor); "
          f"feature frame targets 512x512 10 lines <= 50 ms, 1920x1080 20 lines <= 300 ms")
    print(f"{'case':40} {'core ms':>9} {'libmorph ms':>12} {'ratio':>7} {'compositor ms':>14}"
          + ("  (compositor: baked maps / field in nodes)" if args.compositor else ""))
    for w, h in sizes:
        img8 = test_image(w, h)
        img = img8.astype(np.float32) / 255
        for n in (8, 16):
            src = grid(w, h, n)
            dst = jittered(src, 0.25)
            warp = lambda: morph_mesh.mesh_warp(img, src, dst)        # noqa: E731
            if lib:
                pair = paired_times(warp, lambda: libmorph_warp(lib, img8, src, dst))
                core, ref, ratio = pair.ours, pair.theirs, pair.ratio
            else:
                core, ref, ratio = median_time(warp), float("nan"), float("nan")
            comp = compositor_ms(w, h, morph.MorphSpec("MESH", src, dst)) if args.compositor else "-"
            print(f"{f'mesh warp {w}x{h} {n}x{n}':40} {core * 1e3:9.1f} {ref * 1e3:12.1f} "
                  f"{ratio:7.2f} {comp:>14}")
            if lib and morph_sample.THREADS > 1:     # libmorph runs on one thread: the like-for-like figure
                threads, morph_sample.THREADS = morph_sample.THREADS, 1
                try:
                    pair = paired_times(warp, lambda: libmorph_warp(lib, img8, src, dst))
                finally:
                    morph_sample.THREADS = threads
                print(f"{f'  the same on one thread':40} {pair.ours * 1e3:9.1f} {pair.theirs * 1e3:12.1f} "
                      f"{pair.ratio:7.2f} {'-':>14}")
        for n in (10, 20):
            src, dst = random_lines(w, h, n)
            spec = morph.MorphSpec("FEATURE", src, dst)
            exact = replace(spec, tolerance=0.0)
            warp = median_time(lambda: morph_lines.feature_warp(img, src, dst), 5)
            pair = paired_times(lambda: morph.morph_frame(img, img, spec, 0.5, 0.5),
                                lambda: morph.morph_frame(img, img, exact, 0.5, 0.5))
            frame = pair.ours
            comp, ratio = "-", "-"
            if args.compositor:
                maps = compositor_seconds(w, h, spec)
                comp = f"{'-' if maps is None else f'{maps * 1e3:.1f}'} / {compositor_ms(w, h, spec, True)}"
                ratio = "-" if maps is None else f"{frame / maps:.2f}"
            limit = FRAME_TARGETS.get((w, h, n))
            verdict = "" if limit is None else f"  target <= {limit:g} ms: {'met' if frame * 1e3 <= limit else 'NOT met'}"
            print(f"{f'feature warp {w}x{h} {n} lines':40} {warp * 1e3:9.1f} {'-':>12} {'-':>7} {'-':>14}"
                  f"  field exact at every pixel")
            print(f"{f'feature morph frame {w}x{h} {n} lines':40} {frame * 1e3:9.1f} {'-':>12} "
                  f"{ratio:>7} {comp:>14}{verdict}")
            print(f"{'  its field, measured':40} {field_accuracy(spec, w, h)}")
            print(f"{'  the same, field exact at every pixel':40} {pair.theirs * 1e3:9.1f} {'-':>12} "
                  f"{'-':>7} {'-':>14}  adaptive / exact {pair.ratio:.2f}")
    if lib is None:
        print("libmorph not found (apt-get install libmorph): no reference column")
    return 0


if __name__ == "__main__":
    sys.exit(main())

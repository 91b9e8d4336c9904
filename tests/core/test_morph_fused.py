"""Core tests of the mesh frame's fused dissolve (mesh.mesh_dissolve), the kept worker pool (sample.shared_pool)
and bilinear's float32 corner indices (sample._corner_indices): each against the way it was computed before,
bit for bit."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from keyanim_addon.core.morph import frames as morph, light, mesh as morph_mesh, sample as morph_sample
from .morph_bench import bench_module


def pictures(h: int, w: int, transparent: bool) -> tuple:
    """Two different float32 RGBA pictures (premultiplied, random alpha if transparent)."""
    bench = bench_module()
    first = bench.test_image(w, h).astype(np.float32) / 255
    if transparent:
        first[..., 3] = np.random.default_rng(3).random((h, w)).astype(np.float32)
        first[..., :3] *= first[..., 3:]
    return first, np.ascontiguousarray(first[::-1, ::-1])


def separate(s: np.ndarray, t: np.ndarray, spec: morph.MorphSpec, w: float, d: float, space: str) -> np.ndarray:
    """The frame as two whole mesh warps mixed by cross_dissolve (what morph_frame computed before the fusion)."""
    finish = None
    if space == "LINEAR":
        s, t = light.convert(s, True), light.convert(t, True)
        finish = morph._encoder(spec, s, t)
    mid = spec.shape_at(w)
    return morph.cross_dissolve(morph_mesh.mesh_warp(s, spec.source, mid, spec.border),
                                morph_mesh.mesh_warp(t, spec.target, mid, spec.border), d, finish)


@pytest.mark.parametrize("size", [(64, 96), (150, 200), (300, 257)])
@pytest.mark.parametrize("border", ["CLAMP", "TRANSPARENT"])
@pytest.mark.parametrize("space", ["FILE", "LINEAR"])
@pytest.mark.parametrize("transparent", [False, True])
def test_fused_mesh_frame_is_the_two_warps_dissolved_bit_for_bit(size, border, space, transparent):
    """Warp weights 0 and 1 leave one image unwarped (its mesh is the in-between one), 0.5 warps both; measured:
    equal bits in all 96 frames."""
    h, w = size
    bench = bench_module()
    s, t = pictures(h, w, transparent)
    grid = bench.grid(w, h, 5)
    spec = morph.MorphSpec("MESH", grid, bench.jittered(grid, 0.2), border=border)
    for wt, d in ((0.5, 0.5), (0.0, 0.3), (1.0, 0.8), (0.3, 0.0)):
        fused = morph.morph_frame(s, t, spec, wt, d, space)
        assert np.array_equal(fused, separate(s, t, spec, wt, d, space))


def test_fused_mesh_frame_matches_where_a_pass_falls_back_to_prefix_sums(monkeypatch):
    """A column squeezed from 66 to 5 pixels (13 source pixels into one) sends those blocks to resample_planes;
    the fused frame still equals the separate one bit for bit (measured: equal; the fallback ran)."""
    h, w = 150, 200
    bench = bench_module()
    s, t = pictures(h, w, False)
    grid = bench.grid(w, h, 4)
    squeezed = grid.copy()
    squeezed[1:-1, 1, 0] = 5.0
    calls = []
    planes = morph_mesh.resample_planes
    monkeypatch.setattr(morph_mesh, "resample_planes", lambda *a: calls.append(1) or planes(*a))
    for source, target in ((grid, squeezed), (squeezed, grid)):
        spec = morph.MorphSpec("MESH", source, target)
        for space in ("FILE", "LINEAR"):
            assert np.array_equal(morph.morph_frame(s, t, spec, 1.0, 0.4, space),
                                  separate(s, t, spec, 1.0, 0.4, space))
    assert calls


def test_fused_mesh_frame_refuses_images_of_different_shapes():
    bench = bench_module()
    grid = bench.grid(96, 64, 4)
    s, _ = pictures(64, 96, False)
    with pytest.raises(ValueError, match="equal image shapes"):
        morph_mesh.mesh_dissolve(s, s[:, :80], grid, grid, grid, 0.5)


def test_shared_pool_is_kept_and_runs_nested_blocks_serially(monkeypatch):
    """Two frames use the same worker threads; a block that calls for_blocks itself runs its work in its own
    thread (no deadlock on the pool it runs in); one thread means no pool."""
    monkeypatch.setattr(morph_sample, "THREADS", 2)
    pool = morph_sample.shared_pool()
    assert pool is not None and morph_sample.shared_pool() is pool
    seen = []

    def outer(k: int) -> None:
        """Record the inner blocks' threads."""
        me = threading.get_ident()
        morph_sample.for_blocks(lambda j: seen.append((me, threading.get_ident())), range(3))

    morph_sample.for_blocks(outer, range(4))
    assert len(seen) == 12 and all(a == b for a, b in seen)
    monkeypatch.setattr(morph_sample, "THREADS", 1)
    assert morph_sample.shared_pool() is None


@pytest.mark.parametrize("fancy", [False, True])
@pytest.mark.parametrize("size", [(2, 2), (3, 64), (64, 3), (201, 333)])
def test_bilinear_corner_indices_read_as_the_clamped_corners_did(monkeypatch, size, fancy):
    """Positions inside, on the last column and row (weight 0 on the pixel beyond), on the corners and far outside,
    1, 3 and 4 channels, np.take and fancy indexing: the float32 indices (negative ones past the edge) give the bits
    the integer corners with the edge pixel read twice gave (MAGIC_PIXELS = 0 forces those); measured: equal."""
    h, w = size
    rng = np.random.default_rng(h * w)
    image = rng.random((h, w, 4), dtype=np.float32)
    sx = rng.uniform(-3, w + 3, (40, 61)).astype(np.float32)
    sy = rng.uniform(-3, h + 3, (40, 61)).astype(np.float32)
    sx[0], sy[1] = w, h
    sx[2], sy[2] = w - 0.5, h - 0.5
    sx[3], sy[3] = 0.5, 0.5
    sx[4], sy[4] = np.floor(sx[4]) + 0.5, np.floor(sy[4]) + 0.5          # pixel centres: weights exactly 0
    monkeypatch.setitem(morph_sample._FANCY, np.dtype(np.complex128).str, fancy)
    for c in (1, 3, 4):
        part = np.ascontiguousarray(image[..., :c])
        fast = morph_sample.bilinear(part, sx, sy)
        with monkeypatch.context() as m:
            m.setattr(morph_sample, "MAGIC_PIXELS", 0)
            assert np.array_equal(fast, morph_sample.bilinear(part, sx, sy))

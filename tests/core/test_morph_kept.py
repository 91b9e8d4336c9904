"""Core tests of the morph frames' caller-given `out=` arrays and kept whole-frame arrays (issue 23: no array of
8 MiB or more allocated per frame, which Blender 4.3's jemalloc page-faults in anew): the results bit for bit those
of a frame that allocates, the kept memory bounded, the same from frame to frame and released on a size change.
(That a 1080p frame into out allocates nothing of 8 MiB or more was measured with strace under glibc's malloc with
an 8 MiB mmap threshold: docs/engineering/morph.md, fifth session; tracemalloc's peak cannot show it, being the sum
of the blocks' smaller arrays, 27-36 MB.)"""
from __future__ import annotations

import threading

import numpy as np
import pytest

from keyanim_addon.core.morph import adaptive, frames as morph, lines as morph_lines, mesh as morph_mesh
from keyanim_addon.core.morph import sample as morph_sample
from .morph_bench import bench_module


def pictures(h: int, w: int) -> tuple:
    """Two different float32 RGBA pictures with random alpha, premultiplied."""
    first = bench_module().test_image(w, h).astype(np.float32) / 255
    first[..., 3] = np.random.default_rng(5).random((h, w)).astype(np.float32)
    first[..., :3] *= first[..., 3:]
    return first, np.ascontiguousarray(first[::-1, ::-1])


def specs(h: int, w: int) -> list:
    """A feature morph (adaptive, exact and supersampled field), a mesh morph (both borders) and a dissolve."""
    bench = bench_module()
    src, dst = bench.random_lines(w, h, 6)
    grid = bench.grid(w, h, 5)
    return [morph.MorphSpec("FEATURE", src, dst), morph.MorphSpec("FEATURE", src, dst, tolerance=0.0),
            morph.MorphSpec("FEATURE", src, dst, supersample=2, border="TRANSPARENT"),
            morph.MorphSpec("MESH", grid, bench.jittered(grid, 0.2)),
            morph.MorphSpec("MESH", grid, bench.jittered(grid, 0.2), border="TRANSPARENT"),
            morph.MorphSpec("DISSOLVE")]


@pytest.mark.parametrize("space", ["FILE", "LINEAR"])
def test_frames_into_out_equal_new_frames_bit_for_bit(space):
    """morph_frame with one kept out array over frames of two sizes equals the frame without (measured: equal
    bits in all 48 frames); the array returned is out."""
    for h, w in ((61, 90), (120, 75)):
        s, t = pictures(h, w)
        out = np.full(s.shape, np.nan, np.float32)
        for spec in specs(h, w):
            for wt, d in ((0.5, 0.5), (0.0, 0.3), (1.0, 0.8), (0.3, 0.0)):
                fresh = morph.morph_frame(s, t, spec, wt, d, space)
                got = morph.morph_frame(s, t, spec, wt, d, space, out=out)
                assert got is out
                assert np.array_equal(got, fresh)


def test_sequence_into_out_equals_the_sequence_bit_for_bit():
    """morph_sequence(out=) yields out itself, holding each frame of the sequence without out (measured: equal bits,
    7 frames of a feature and a mesh morph)."""
    h, w = 80, 110
    s, t = pictures(h, w)
    out = np.empty_like(s)
    for spec in specs(h, w)[::3]:
        for (n, ref), (m, got) in zip(morph.morph_sequence(s, t, spec, 7, blend_space="LINEAR"),
                                      morph.morph_sequence(s, t, spec, 7, blend_space="LINEAR", out=out)):
            assert n == m and got is out
            assert np.array_equal(got, ref)


def test_warp_pair_into_out_equals_the_pair_bit_for_bit():
    """warp_pair(out=) writes both warped images into the given pair (measured: equal bits, feature and mesh,
    three warp weights); DISSOLVE returns the images themselves."""
    h, w = 70, 100
    s, t = pictures(h, w)
    pair = (np.empty_like(s), np.empty_like(t))
    for spec in specs(h, w):
        for wt in (0.0, 0.4, 1.0):
            ref = morph.warp_pair(s, t, spec, wt)
            got = morph.warp_pair(s, t, spec, wt, out=pair)
            if spec.method == "DISSOLVE":
                assert got[0] is s and got[1] is t
                continue
            assert got[0] is pair[0] and got[1] is pair[1]
            assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])


def test_bad_out_is_refused_naming_it():
    """A wrong shape, dtype, a non-contiguous array, one of the inputs as out, or one array twice as warp_pair's
    pair: ValueError naming out."""
    h, w = 40, 50
    s, t = pictures(h, w)
    spec = specs(h, w)[0]
    for bad in (np.empty((h, w, 3), np.float32), np.empty((h, w, 4), np.float64),
                np.empty((h, 2 * w, 4), np.float32)[:, ::2], s, t):
        with pytest.raises(ValueError, match="out"):
            morph.morph_frame(s, t, spec, 0.5, 0.5, out=bad)
    with pytest.raises(ValueError, match="out"):
        next(morph.morph_sequence(s, t, specs(h, w)[3], 5, out=t))
    same = np.empty_like(s)
    for spec in (spec, specs(h, w)[3]):
        with pytest.raises(ValueError, match="out"):
            morph.warp_pair(s, t, spec, 0.5, out=(same, same))


def test_kept_arrays_are_bounded_and_follow_the_image_size():
    """After any number of feature and mesh frames the process keeps exactly one pass-1 image and one node-row
    array, of the last size's shape (the earlier size's released); measured: 2 arrays, their bytes the two
    shapes' exactly, at the same addresses in every frame of a size."""
    kept = morph_sample.FRAME_ARRAYS
    kept.release()
    for h, w in ((64, 96), (100, 80)):
        s, t = pictures(h, w)
        feature, mesh = specs(h, w)[0], specs(h, w)[3]
        plan_rows = adaptive.AdaptiveField.node_rows_shape(morph_lines.FieldPlan(
            feature.shape_at(0.5), [feature.source, feature.target], feature.params), w, h)
        expect = (4 * int(np.prod(plan_rows)) + 4 * (morph_mesh.PAD_LOW + h + morph_mesh.PAD_HIGH) * w * 4)
        where = None
        for _ in range(3):
            morph.morph_frame(s, t, feature, 0.5, 0.5)
            morph.morph_frame(s, t, mesh, 0.5, 0.5)
            assert kept.kept_bytes() == expect
            now = {k: a.__array_interface__["data"][0] for k, a in kept._arrays.items()}
            assert where is None or now == where        # the same memory frame after frame
            where = now
        assert sorted(where) == ["node_rows", "pass_one"]
    kept.release()
    assert kept.kept_bytes() == 0


def test_a_leased_name_gives_a_second_caller_its_own_array():
    """While one frame holds the kept array, a second lease of the name (another thread's frame) gets a different
    array, not kept; after both, the kept one is lent again."""
    kept = morph_sample.FrameArrays()
    with kept.lease("x", (4, 5)) as first:
        seen = []
        thread = threading.Thread(target=lambda: seen.append(kept.lease("x", (4, 5)).__enter__()))
        thread.start()
        thread.join()
        assert seen[0] is not first and not np.shares_memory(seen[0], first)
    with kept.lease("x", (4, 5)) as again:
        assert again is first
    assert kept.kept_bytes() == first.nbytes

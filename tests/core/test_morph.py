"""Core tests of the image morphs: closed forms, an independent per-pixel Beier-Neely, scipy's PCHIP
and Debian's libmorph (xmorph) as references. Measured errors are stated next to each bound."""
from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from keyanim_addon.core.morph import frames as morph, lines as morph_lines, mesh as morph_mesh, sample as morph_sample
from .morph_bench import bench_module

TRAPZ = getattr(np, "trapezoid", None) or np.trapz


def photo_like(h: int = 48, w: int = 64, seed: int = 1) -> np.ndarray:
    """An RGBA uint8 picture with noise and edges (worst case for exactness)."""
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (h, w, 4), dtype=np.uint8)


def ramp(h: int, w: int) -> np.ndarray:
    """Float image whose channels are x, y (pixel centres) and a constant: bilinear is exact on it."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float32) + 0.5
    return np.stack([x, y, np.full_like(x, 3.0)], -1)


# ---------------------------------------------------------------- identity and dissolve

def test_identity_warps_reproduce_the_image_exactly():
    img = morph_sample.to_float_image(photo_like())
    h, w = img.shape[:2]
    lines = np.array([[5, 5, 40, 9], [10, 30, 12, 44], [50, 3, 60, 40]], float)
    out = morph_lines.feature_warp(img, lines, lines)
    assert np.array_equal(out, img)                        # measured: max error 0
    mesh = bench_module().jittered(bench_module().grid(w, h, 5), 0.3)
    out = morph_mesh.mesh_warp(img, mesh, mesh + 0.0)
    assert np.array_equal(out, img)
    # an identity that goes through the two passes (not the early return): exact too
    tmp_mesh = mesh.copy()
    tmp_mesh[2, 2, 0] += 1e-12
    assert np.array_equal(morph_mesh.mesh_warp(img, mesh, tmp_mesh), img)


def test_cross_dissolve_is_the_course_formula():
    s = morph_sample.to_float_image(photo_like(seed=2))
    t = morph_sample.to_float_image(photo_like(seed=3))
    for tau in (0.0, 0.25, 1.0):
        want = s.astype(np.float64) * (1 - tau) + t.astype(np.float64) * tau
        assert np.abs(morph.cross_dissolve(s, t, tau) - want).max() < 1e-6   # float32 round-off
    assert np.array_equal(morph.cross_dissolve(s, t, 0.0), s)
    assert np.array_equal(morph.cross_dissolve(s, t, 1.0), t)


# ---------------------------------------------------------------- Beier-Neely

def similarity(theta: float, scale_u: float, shift: tuple, centre: np.ndarray, e: np.ndarray):
    """Closed-form source position of one line pair: rotate by theta, scale the u axis, shift."""
    n = np.array([-e[1], e[0]])
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])

    def src(x: np.ndarray) -> np.ndarray:
        rel = x - centre
        local = scale_u * (rel @ e)[:, None] * e + (rel @ n)[:, None] * n
        return centre + local @ rot.T + np.asarray(shift)
    return src


@pytest.mark.parametrize("theta,scale_u,shift", [(0.0, 1.0, (3.25, -2.5)),
                                                 (0.3, 1.0, (0.0, 0.0)),
                                                 (0.0, 1.6, (0.0, 0.0)),
                                                 (-0.2, 0.7, (1.5, 2.0))])
def test_single_line_pair_moves_pixels_as_the_closed_form_says(theta, scale_u, shift):
    h, w = 60, 80
    img = ramp(h, w)
    p, q = np.array([30.0, 25.0]), np.array([50.0, 35.0])
    e = (q - p) / np.linalg.norm(q - p)
    centre = (p + q) / 2
    src = similarity(theta, scale_u, shift, centre, e)
    dest_line = np.concatenate([p, q])[None]
    source_line = src(np.stack([p, q])).ravel()[None]
    out = morph_lines.feature_warp(img, source_line, dest_line)
    y, x = np.mgrid[0:h, 0:w] + 0.5
    pts = np.stack([x.ravel(), y.ravel()], 1)
    want = src(pts)
    inside = ((want[:, 0] > 0.5) & (want[:, 0] < w - 0.5) & (want[:, 1] > 0.5)
              & (want[:, 1] < h - 0.5))
    got = out.reshape(-1, 3)[inside, :2]
    err = np.abs(got - want[inside]).max()
    assert inside.sum() > 1500
    assert err < 1e-4                                       # measured 2e-7 .. 8e-6 px (float32)


def reference_beier_neely(x: float, y: float, dst: np.ndarray, src: np.ndarray,
                          a: float, b: float, p: float) -> tuple[float, float]:
    """Beier & Neely 1992, multiple lines, written pixel by pixel in float64 from the paper."""
    dsum = np.zeros(2)
    wsum = 0.0
    X = np.array([x, y])
    for (px, py, qx, qy), (spx, spy, sqx, sqy) in zip(dst, src):
        P, Q, Ps, Qs = map(np.array, ([px, py], [qx, qy], [spx, spy], [sqx, sqy]))
        d = Q - P
        perp = np.array([-d[1], d[0]])
        u = (X - P) @ d / (d @ d)
        v = (X - P) @ perp / math.sqrt(d @ d)
        ds = Qs - Ps
        perps = np.array([-ds[1], ds[0]])
        Xs = Ps + u * ds + v * perps / math.sqrt(ds @ ds)
        if u < 0:
            dist = math.dist(X, P)
        elif u > 1:
            dist = math.dist(X, Q)
        else:
            dist = abs(v)
        weight = (math.sqrt(d @ d) ** p / (a + dist)) ** b
        dsum += (Xs - X) * weight
        wsum += weight
    return tuple(X + dsum / wsum)


@pytest.mark.parametrize("a,b,p", [(1.0, 2.0, 0.5), (0.5, 1.3, 0.0), (2.0, 1.0, 1.0)])
def test_field_matches_a_per_pixel_reference(a, b, p):
    dst = np.array([[5, 5, 25, 8], [30, 30, 10, 28], [12, 15, 13, 35]], float)
    src = dst + np.array([[2, -1, 3, 2], [-4, 1, 0, 3], [1, 1, -2, 0]], float)
    params = morph_lines.FieldParams(a, b, p)
    (sx, sy), = morph_lines.field_coords(np.arange(40) + 0.5, np.arange(36) + 0.5, dst, [src], params)
    err = 0.0
    for j in range(36):
        for i in range(40):
            rx, ry = reference_beier_neely(i + 0.5, j + 0.5, dst, src, a, b, p)
            err = max(err, abs(sx[j, i] - rx), abs(sy[j, i] - ry))
    assert err < 5e-5                                       # measured 3e-6 px (float32)


def test_bilinear_sampling_at_fractional_positions_and_borders():
    img = np.arange(12, dtype=np.float32).reshape(3, 4, 1)  # value = 4 * row + column
    sx = np.array([[0.5, 1.25, 2.0, 3.5, 9.0]], np.float32)
    sy = np.array([[0.5, 0.5, 1.75, 2.5, 1.5]], np.float32)
    got = morph_sample.bilinear(img, sx, sy)[0, :, 0]
    # inside: 4 (y - 0.5) + (x - 0.5); clamped beyond the last pixel centre
    assert np.allclose(got, [0.0, 0.75, 6.5, 11.0, 7.0], atol=1e-6)
    got = morph_sample.bilinear(img, np.array([[-0.5, 0.0, 4.5]], np.float32),
                                np.array([[1.5, 1.5, 1.5]], np.float32), "TRANSPARENT")[0, :, 0]
    assert np.allclose(got, [0.0, 2.0, 0.0], atol=1e-6)    # half a pixel out: halfway to 0


def test_transparent_and_clamped_borders():
    img = np.ones((20, 20, 4), np.float32)
    line = np.array([[5.0, 10, 15, 10]])
    shifted = line + [8.0, 0, 8, 0]                        # reads 8 px to the right
    clamp = morph_lines.feature_warp(img, shifted, line, border="CLAMP")
    clear = morph_lines.feature_warp(img, shifted, line, border="TRANSPARENT")
    assert np.all(clamp == 1.0)
    assert np.all(clear[:, -5:, 3] == 0.0) and np.all(clear[:, :10, 3] == 1.0)


def test_supersampling_averages_subpixels():
    img = ramp(30, 30)
    line = np.array([[5.0, 5, 20, 25]])
    plain = morph_lines.feature_warp(img, line + 1.0, line)
    ss = morph_lines.feature_warp(img, line + 1.0, line, supersample=3)
    assert np.abs(plain - ss)[3:-3, 3:-3].max() < 1e-4      # linear image: mean of subsamples = centre
    checker = np.indices((30, 30)).sum(0)[..., None].astype(np.float32) % 2
    squeeze = np.array([[10.0, 10, 20, 10]])                 # source line 4x longer: 4x minification
    wide = np.array([[-5.0, 10, 35, 10]])
    alias = morph_lines.feature_warp(checker, wide, squeeze)[8:12, 12:18, 0]
    smooth = morph_lines.feature_warp(checker, wide, squeeze, supersample=4)[8:12, 12:18, 0]
    assert smooth.std() < alias.std()                         # less aliasing with supersampling


# ---------------------------------------------------------------- Smythe two-pass mesh warp

def pchip3_closed_form(x: np.ndarray, knots_x: tuple, knots_y: tuple) -> np.ndarray:
    """Monotone cubic Hermite through three increasing knots, written out (Fritsch-Carlson, Moler)."""
    (x0, x1, x2), (y0, y1, y2) = knots_x, knots_y
    h0, h1 = x1 - x0, x2 - x1
    d0, d1 = (y1 - y0) / h0, (y2 - y1) / h1
    w1, w2 = 2 * h1 + h0, h1 + 2 * h0
    m1 = (w1 + w2) / (w1 / d0 + w2 / d1)
    m0 = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
    m2 = ((2 * h1 + h0) * d1 - h1 * d0) / (h0 + h1)
    m0 = m0 if m0 * d0 > 0 else 0.0
    m2 = m2 if m2 * d1 > 0 else 0.0
    out = np.empty_like(x)
    for seg, (xa, xb, ya, yb, ma, mb) in enumerate([(x0, x1, y0, y1, m0, m1), (x1, x2, y1, y2, m1, m2)]):
        sel = (x >= xa) & (x <= xb) if seg == 0 else (x > xa)
        hh = xb - xa
        t = (x[sel] - xa) / hh
        out[sel] = ((2 * t**3 - 3 * t**2 + 1) * ya + (t**3 - 2 * t**2 + t) * hh * ma
                    + (-2 * t**3 + 3 * t**2) * yb + (t**3 - t**2) * hh * mb)
    return out


def test_translated_interior_point_matches_the_closed_form_1d_spline():
    w, h, d = 80, 65, 9.0                                   # odd height: a scanline at y = h / 2
    src = bench_module().grid(w, h, 3)
    dst = src.copy()
    dst[1, 1, 0] += d
    row = np.array([h / 2])
    edges = np.arange(w + 1, dtype=np.float64)
    got = morph_mesh.pass_maps_x(src, dst, row, edges)[0]
    want = pchip3_closed_form(edges, (0, w / 2 + d, w), (0, w / 2, w))
    assert np.abs(got - want).max() < 1e-9                  # measured ~1e-13 px
    scipy_map = PchipInterpolator([0, w / 2 + d, w], [0, w / 2, w])(edges)
    assert np.abs(got - scipy_map).max() < 1e-9
    # the image: x ramp, pass 2 is the identity here (rows stay straight)
    out = morph_mesh.mesh_warp(ramp(h, w), src, dst)[h // 2, :, 0]
    stretched = np.flatnonzero(np.diff(want) <= 1.0)
    stretched = stretched[(want[stretched] + want[stretched + 1]) / 2 >= 0.5]  # not the clamped edge
    centres = pchip3_closed_form(edges[:-1] + 0.5, (0, w / 2 + d, w), (0, w / 2, w))
    # where the warp stretches, linear interpolation of the ramp: exactly the mapped centre
    lin_err = np.abs(out[stretched] - (want[stretched] + want[stretched + 1]) / 2).max()
    assert lin_err < 1e-3                                   # measured 1.5e-5 (float32)
    assert np.abs(centres[stretched] - (want[stretched] + want[stretched + 1]) / 2).max() < 0.01
    # where it compresses, the mean of the staircase (cell j holds j + 0.5) over the mapped pixel
    squeezed = np.flatnonzero(np.diff(want) > 1.0)
    fine = np.linspace(0, 1, 4001)
    for k in squeezed:
        xs = want[k] + (want[k + 1] - want[k]) * fine
        mean = TRAPZ(np.floor(xs) + 0.5, xs) / (xs[-1] - xs[0])
        assert abs(out[k] - mean) < 2e-3                    # measured ~3e-4 (trapezoid rule)
    assert squeezed.size > 10


def test_pchip_batch_matches_scipy():
    rng = np.random.default_rng(4)
    xk = np.cumsum(rng.uniform(0.5, 5, (6, 9)), axis=1)
    yk = np.cumsum(rng.uniform(-1, 3, (6, 9)), axis=1)
    xq = np.sort(rng.uniform(xk[:, :1], xk[:, -1:], (6, 50)), axis=1)
    got = morph_mesh.pchip_eval(xk, yk, xq)
    want = np.stack([PchipInterpolator(a, b)(q) for a, b, q in zip(xk, yk, xq)])
    assert np.abs(got - want).max() < 1e-10                 # measured ~1e-14


def test_two_pass_agrees_with_libmorph():
    bench = bench_module()
    lib = bench.load_libmorph()
    if lib is None:
        pytest.skip("libmorph not installed (apt-get install libmorph)")
    w = h = 128
    src = bench.grid(w, h, 6)
    one = src.copy()
    one[2, 2, 0] += 6.0
    y, x = np.mgrid[0:h, 0:w]
    ramps = np.stack([x, y, np.zeros_like(x)], -1).astype(np.uint8)   # value = pixel index
    # xmorph's splines take each knot's slope from its neighbours' secant (zero at extrema)
    # instead of Fritsch-Carlson's harmonic mean, so the mappings differ a little inside cells
    for dst, mean_px, max_px in ((one, 0.15, 1.5), (bench.jittered(src, 0.2, seed=3), 0.8, 2.5)):
        ours = morph_mesh.mesh_warp(ramps.astype(np.float32), src, dst)[2:-2, 2:-2, :2]
        ref = bench.libmorph_warp(lib, ramps, src, dst, "bilinear")[2:-2, 2:-2, :2]
        diff = np.abs(ours - ref)
        assert diff.mean() < mean_px      # measured 0.066 px (one point), 0.57 px (jittered)
        assert diff.max() < max_px        # measured 1.06 px, 1.93 px (incl. 8-bit rounding 0.5)
    img8 = bench.test_image(w, h)
    assert np.array_equal(bench.libmorph_warp(lib, img8, src, src, "bilinear"), img8)


def prefix_sum_two_pass(image: np.ndarray, src: np.ndarray, dst: np.ndarray, border: str) -> np.ndarray:
    """The two passes written the other way: float64 maps (pass_maps_x / pass_maps_y) and
    prefix-sum area resampling (resample_planes) on whole lines, no blocks and no taps."""
    h, w, c = image.shape
    maps_x = morph_mesh.pass_maps_x(src, dst, np.arange(h) + 0.5, np.arange(w + 1.0))
    tmp = morph_sample.resample_planes(np.moveaxis(image, 2, 0), maps_x, border)     # (C, H, W)
    maps_y = morph_mesh.pass_maps_y(src, dst, np.arange(w) + 0.5, np.arange(h + 1.0))
    out = morph_sample.resample_planes(tmp.transpose(0, 2, 1), maps_y, border)       # (C, W, H)
    return out.transpose(2, 1, 0)


@pytest.mark.parametrize("border", ["CLAMP", "TRANSPARENT"])
@pytest.mark.parametrize("n,jitter", [(5, 0.3), (9, 0.45)])
def test_blocked_tap_warp_equals_the_prefix_sum_two_pass(border, n, jitter):
    """mesh_warp's box-filter taps in blocks against whole-line prefix-sum resampling."""
    img = morph_sample.to_float_image(photo_like(150, 200, seed=n))
    bench = bench_module()
    src = bench.grid(200, 150, n)
    dst = bench.jittered(src, jitter, seed=n)
    got = morph_mesh.mesh_warp(img, src, dst, border)
    want = prefix_sum_two_pass(img, src, dst, border)
    # both round positions and sums to float32 (ulp 1.5e-5 at 200 px); on this noise picture
    assert np.abs(got - want).max() < 1e-4               # measured 2.9e-5 to 3.3e-5, mean 1.8e-6


def test_strong_compression_falls_back_to_prefix_sums(monkeypatch):
    """A mesh column squeezed 8x needs more than MAX_TAPS taps: those blocks use resample_planes."""
    h, w = 96, 240
    img = morph_sample.to_float_image(photo_like(h, w, seed=9))
    src = bench_module().grid(w, h, 4)                    # columns at x = 0, 80, 160, 240
    dst = src.copy()
    dst[1:-1, 1, 0] = 150.0                               # 80 source px land in 10 target px
    dst[1:-1, 1, 1] += 7.0
    maps = morph_mesh.pass_maps_x(src, dst, np.arange(h) + 0.5, np.arange(w + 1.0))
    assert np.diff(maps, axis=1).max() > morph_mesh.MAX_TAPS   # measured 11.0 source px per pixel
    calls = []

    def counted(*args):
        calls.append(args[1].shape)
        return morph_sample.resample_planes(*args)

    monkeypatch.setattr(morph_mesh, "resample_planes", counted)
    monkeypatch.setattr(morph_mesh, "BLOCK_PIXELS", 0)    # blocks of ROW_BLOCK = 64 rows however narrow
    assert morph_mesh.block_rows(w) == 64
    for border in ("CLAMP", "TRANSPARENT"):
        got = morph_mesh.mesh_warp(img, src, dst, border)
        want = prefix_sum_two_pass(img, src, dst, border)
        assert np.abs(got - want).max() < 1e-4           # measured 2.4e-5, 2.5e-5 (float32 positions)
    # every pass-1 block (64 + 32 rows) falls back, in both runs; pass 2 (7 px shifts) does not
    assert sorted(calls) == [(32, w + 1)] * 2 + [(64, w + 1)] * 2
    # the same down the columns: pass 2's blocks that cross the squeezed rows fall back
    tall = morph_sample.to_float_image(photo_like(w, h, seed=10))          # 240 rows, 96 columns
    src = bench_module().grid(h, w, 4)                                     # rows at y = 0, 80, 160
    dst = src.copy()
    dst[1, 1:-1, 1] = 150.0
    calls.clear()
    got = morph_mesh.mesh_warp(tall, src, dst)
    assert np.abs(got - prefix_sum_two_pass(tall, src, dst, "CLAMP")).max() < 1e-4   # measured 2.6e-5
    assert calls and all(shape[0] == h for shape in calls)                 # (columns, rows + 1)


@pytest.mark.parametrize("threads", [1, 3])
def test_thread_count_changes_no_pixel(monkeypatch, threads):
    """One thread runs every block (and pass 2's spline set-up) in the caller; three share a pool: both give
    exactly the default's result, for a mesh warp and a feature frame."""
    img = morph_sample.to_float_image(photo_like(150, 260, seed=13))
    other = morph_sample.to_float_image(photo_like(150, 260, seed=14))
    src = bench_module().grid(260, 150, 5)
    dst = bench_module().jittered(src, 0.3, seed=6)
    src_lines, dst_lines = bench_module().random_lines(260, 150, 6, seed=2)
    spec = morph.MorphSpec("FEATURE", src_lines, dst_lines)
    mesh_default = morph_mesh.mesh_warp(img, src, dst)
    frame_default = morph.morph_frame(img, other, spec, 0.4, 0.7)
    monkeypatch.setattr(morph_sample, "THREADS", threads)
    monkeypatch.setattr(morph_mesh, "BLOCK_PIXELS", 0)                   # 3 blocks of 64 rows, not one
    assert np.array_equal(morph_mesh.mesh_warp(img, src, dst), mesh_default)
    assert np.array_equal(morph.morph_frame(img, other, spec, 0.4, 0.7), frame_default)


def test_narrow_images_get_taller_blocks_with_the_same_result(monkeypatch):
    """Images narrower than BLOCK_PIXELS / ROW_BLOCK are warped in blocks of BLOCK_PIXELS pixels (fewer numpy
    calls); the block height does not change a pixel."""
    assert morph_mesh.block_rows(1920) == morph_mesh.ROW_BLOCK == 64
    assert morph_mesh.block_rows(512) == 128 and morph_mesh.block_rows(100) == 655
    img = morph_sample.to_float_image(photo_like(200, 300, seed=12))
    src = bench_module().grid(300, 200, 6)
    dst = bench_module().jittered(src, 0.3, seed=4)
    tall = morph_mesh.mesh_warp(img, src, dst)                            # 218-row blocks: one per pass
    monkeypatch.setattr(morph_mesh, "BLOCK_PIXELS", 0)
    assert np.array_equal(morph_mesh.mesh_warp(img, src, dst), tall)      # 64-row blocks


# ---------------------------------------------------------------- sequences and input

def test_sequence_ends_are_the_images_and_weights_follow_kinegraphs():
    s = photo_like(seed=5)
    t = photo_like(seed=6)
    S, T, msg = morph.match_images(s, t)
    assert msg == ""
    spec = morph.parse_spec({"method": "feature", "source_lines": [[5, 5, 30, 10]],
                             "target_lines": [[8, 6, 28, 20]],
                             "warp": {"kind": "EASE_IN_OUT", "shape": "SINE"},
                             "dissolve": "linear"})
    frames = dict(morph.morph_sequence(S, T, spec, 5))
    assert np.array_equal(frames[1], S) and np.array_equal(frames[5], T)
    n, w, d = morph.sequence_weights(spec, 5)
    tn = (n - 1) / 4
    assert np.allclose(w, (1 - np.cos(np.pi * tn)) / 2, atol=1e-12)
    assert np.allclose(d, tn)
    part = dict(morph.morph_sequence(S, T, spec, 5, first=3, last=4))
    assert sorted(part) == [3, 4] and np.array_equal(part[3], frames[3])


def test_mid_frame_is_both_warps_dissolved():
    S, T, _ = morph.match_images(photo_like(seed=7), photo_like(seed=8))
    src = bench_module().grid(64, 48, 4)
    dst = bench_module().jittered(src, 0.2)
    spec = morph.MorphSpec("MESH", src, dst)
    mid = (src + dst) / 2
    want = 0.7 * morph_mesh.mesh_warp(S, src, mid) + 0.3 * morph_mesh.mesh_warp(T, dst, mid)
    assert np.abs(morph.morph_frame(S, T, spec, 0.5, 0.3) - want).max() < 1e-6


def test_pixel_types_and_sizes():
    rgb8 = np.full((10, 12, 3), 255, np.uint8)
    gray16 = np.full((20, 24), 65535, np.uint16)
    S, T, msg = morph.match_images(rgb8, gray16)
    assert S.shape == T.shape == (10, 12, 3) and "24x20 resampled to the source's 12x10" in msg
    assert np.allclose(T, 1.0) and np.allclose(S, 1.0)
    S, T, _ = morph.match_images(np.zeros((4, 4, 4), np.float32), rgb8[:4, :4])
    assert T.shape == (4, 4, 4) and np.all(T[..., 3] == 1.0)
    big = np.zeros((2, 8, 1), np.float32)
    big[:, ::2] = 1.0
    small = morph_sample.resize(big, 2, 4)
    assert np.allclose(small, 0.5)                            # area resampling averages pairs


def test_spec_json_round_trip():
    data = {"method": "mesh", "source_mesh": bench_module().grid(32, 32, 3).tolist(),
            "target_mesh": bench_module().grid(32, 32, 3).tolist(),
            "warp": {"kind": "SKETCHED", "samples": [[0, 0], [0.5, 0.8], [1, 1]]}}
    spec = morph.parse_spec(data)
    again = morph.parse_spec(morph.spec_to_json(spec))
    assert np.array_equal(again.source, spec.source)
    assert np.allclose(again.warp(np.array([0.5])), 0.8)


@pytest.mark.parametrize("data,reason", [
    ({"method": "feature", "source_lines": [[1, 1, 1, 1]], "target_lines": [[0, 0, 5, 5]]},
     "zero length"),
    ({"method": "feature", "source_lines": [[1, 1, 9, 1]], "target_lines": [[0, 0, 5, 5], [1, 1, 2, 2]]},
     "must pair up"),
    ({"method": "mesh", "source_mesh": [[[0, 0], [32, 0]], [[0, 32], [32, 32]]],
      "target_mesh": [[[0, 0], [16, 0], [32, 0]], [[0, 32], [16, 32], [32, 32]]]}, "differ in size"),
    ({"method": "swirl"}, "method must be"),
    ({"method": "feature", "source_lines": [[1, 1, 9, 1]], "target_lines": [[0, 0, 5, 5]], "a": 0},
     "a must be > 0"),
    ({"method": "dissolve", "warp": {"kind": "BOUNCE"}}, "unknown kinegraph kind"),
    ({"method": "feature", "source_lines": [[1, 1, 9, 1]], "target_lines": [[0, 0, 5, 5]], "b": "two"},
     "'b' must be a number"),
    ({"method": "dissolve", "supersample": 20}, "supersample must be an integer from 1 to 8"),
    ({"method": "mesh", "source_mesh": [[[0, 0], [32, 0]], [[0, 32]]], "target_mesh": [[[0, 0]]]},
     "inhomogeneous|differ in size|must be rows"),
])
def test_bad_specs_are_refused_with_the_reason(data, reason):
    with pytest.raises(ValueError, match=reason):
        morph.parse_spec(data)


def test_folded_and_unfixed_meshes_are_refused():
    src = bench_module().grid(32, 32, 4)
    folded = src.copy()
    folded[1, 1, 0] = folded[1, 2, 0] + 1                    # row 1 no longer increasing in x
    with pytest.raises(ValueError, match="folded: row 1"):
        morph_mesh.check_mesh_pair(src, folded, 32, 32)
    folded = src.copy()
    folded[2, 1, 1] = folded[1, 1, 1] - 1
    with pytest.raises(ValueError, match="folded: column 1"):
        morph_mesh.check_mesh_pair(src, folded, 32, 32)
    loose = src.copy()
    loose[0, 1, 1] = 2.0
    with pytest.raises(ValueError, match="top row y must be 0"):
        morph_mesh.check_mesh_pair(src, loose, 32, 32)


def test_bad_images_are_refused():
    with pytest.raises(ValueError, match="larger than"):
        morph_sample.to_float_image(np.broadcast_to(np.zeros((1, 1), np.uint8), (20000, 10000)))
    with pytest.raises(ValueError, match="unsupported pixel type"):
        morph_sample.to_float_image(np.zeros((4, 4), np.int64))
    with pytest.raises(ValueError, match="NaN"):
        morph_sample.to_float_image(np.full((4, 4), np.nan, np.float32))
    with pytest.raises(ValueError, match="shape"):
        morph_sample.to_float_image(np.zeros((4, 4, 7), np.uint8))


def test_1080p_frames_fit_in_bounded_memory():
    h, w = 1080, 1920
    img = np.zeros((h, w, 4), np.float32)
    src, dst = bench_module().random_lines(w, h, 20)
    frame = img.nbytes                                      # 33 MB
    # the result and the per-block temporaries of two threads: the warps are dissolved per block;
    # the adaptive field adds its node rows (8.4 MB), the list of exactly computed pixels and
    # blocks 2.5x as large
    for tolerance, bound, measured in ((0.0, 24, 16.1), (morph.DEFAULT_TOLERANCE, 48, 41.3)):
        spec = morph.MorphSpec("FEATURE", src, dst, tolerance=tolerance)
        tracemalloc.start()
        morph.morph_frame(img, img, spec, 0.5, 0.5)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert peak < frame + bound * 2**20, (tolerance, measured, (peak - frame) / 2**20)
    mesh = bench_module().grid(w, h, 16)
    tracemalloc.start()
    morph_mesh.mesh_warp(img, mesh, bench_module().jittered(mesh, 0.3))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # the pass-1 image and the result, plus the spline tables and two threads' blocks
    assert peak < 2 * frame + 56 * 2**20                    # measured 2 frames + 38.4 MB


@pytest.mark.parametrize("n,jitter,mean_px,max_px", [(4, 0.2, 0.02, 0.15), (16, 0.3, 0.04, 0.3)])
def test_composed_mesh_map_follows_the_two_passes(n, jitter, mean_px, max_px):
    """The one-lookup map the compositor reads against the two-pass warp of a coordinate ramp."""
    w, h = 256, 192
    bench = bench_module()
    src = bench.grid(w, h, n)
    dst = bench.jittered(src, jitter, seed=n)
    two = morph_mesh.mesh_warp(ramp(h, w), src, dst)
    sx, sy = morph_mesh.mesh_source_coords(w, h, src, dst)
    err = np.maximum(np.abs(two[..., 0] - sx), np.abs(two[..., 1] - sy))[2:-2, 2:-2]
    # differences come from pass 2 averaging compressed columns and mixing two resampled rows
    assert err.mean() < mean_px        # measured 0.011 px (4x4), 0.019 px (16x16)
    assert err.max() < max_px          # measured 0.083 px, 0.154 px

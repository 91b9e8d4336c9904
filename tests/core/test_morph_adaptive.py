"""The adaptive Beier-Neely field against the exact one, pixel by pixel: its error bound, where it
computes exactly, and what that means for the warped images. Measured errors beside each bound."""
from __future__ import annotations

import numpy as np
import pytest

from keyanim_addon.core.morph import (frames as morph, adaptive as morph_adaptive, lines as morph_lines,
    sample as morph_sample)
from .morph_bench import bench_module

TOL = morph_adaptive.DEFAULT_TOLERANCE


def random_lines(width: int, height: int, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The benchmark's random line pairs (benchmarks/bench_morph.py)."""
    return bench_module().random_lines(width, height, n, seed)


def fields(width: int, height: int, src: np.ndarray, dst: np.ndarray, params: morph_lines.FieldParams,
           tolerance: float = TOL, x0: float = 0.5, y0: float = 0.5):
    """(adaptive, exact) positions (4, H, W) of the two warps toward the mid lines, and the field."""
    mid = 0.5 * (src + dst)
    plan = morph_lines.FieldPlan(mid, [src, dst], params)
    field = morph_adaptive.AdaptiveField(plan, width, height, x0, y0, tolerance)
    got = np.concatenate([field.rows(r, min(height, r + 8)).copy() for r in range(0, height, 8)], 1)
    want = plan.grid(np.arange(width) + x0, np.arange(height) + y0)
    return got, want, field


CASES = [  # (width, height, lines, seed, a, b, p): the parameter range of FieldParams
    (512, 512, 10, 1, 1.0, 2.0, 0.5),
    (512, 512, 10, 2, 0.1, 4.0, 1.0),
    (400, 300, 20, 3, 5.0, 1.0, 0.0),
    (300, 200, 3, 4, 0.01, 8.0, 0.5),
    (333, 211, 6, 7, 2.0, 3.0, 0.2),           # sizes that are no multiple of the node spacing
]


@pytest.mark.parametrize("width,height,n,seed,a,b,p", CASES)
def test_adaptive_field_stays_within_the_tolerance(width, height, n, seed, a, b, p):
    src, dst = random_lines(width, height, n, seed)
    got, want, field = fields(width, height, src, dst, morph_lines.FieldParams(a, b, p))
    err = np.abs(got - want).max()
    assert err <= TOL, err / TOL                     # measured 0.36-0.62 of the tolerance
    assert 0.0 < field.exact_share < 0.6             # measured 19-51 % of the pixels exact


def test_a_larger_tolerance_computes_fewer_cells_exactly():
    src, dst = random_lines(400, 300, 10, 5)
    shares = []
    for tol in (TOL / 4, TOL, TOL * 4):
        got, want, field = fields(400, 300, src, dst, morph_lines.FieldParams(), tol)
        assert np.abs(got - want).max() <= tol       # measured 0.45-0.53 of each
        shares.append(field.exact_share)
    assert shares[0] > shares[1] > shares[2]         # measured 66, 42, 21 %


def test_every_cell_a_line_passes_is_computed_exactly():
    """On a line the field has a kink the nodes cannot see: those cells never interpolate."""
    src, dst = random_lines(300, 200, 8, 9)
    mid = 0.5 * (src + dst)
    plan = morph_lines.FieldPlan(mid, [src, dst], morph_lines.FieldParams())
    field = morph_adaptive.AdaptiveField(plan, 300, 200, 0.5, 0.5, 1.0)    # the loosest tolerance
    g = morph_adaptive.SPACING
    for x1, y1, x2, y2 in mid:
        s = np.linspace(0.0, 1.0, 400)
        x, y = x1 + s * (x2 - x1) - 0.5, y1 + s * (y2 - y1) - 0.5
        inside = (x >= 0) & (x < 300) & (y >= 0) & (y < 200)
        cells = field.exact[(y[inside] // g).astype(int), (x[inside] // g).astype(int)]
        assert cells.all()
    assert field.exact_share < 0.2                   # measured 0.10: the rest interpolates


def test_one_line_pair_is_an_affine_field_reproduced_by_the_interpolation():
    """With one line every pixel moves by the same similarity transform: cubic interpolation is
    exact on it, so only the cells next to the line are computed exactly."""
    src = np.array([[40.0, 50.0, 120.0, 70.0]])
    dst = np.array([[60.0, 40.0, 100.0, 110.0]])
    got, want, field = fields(200, 150, src, dst, morph_lines.FieldParams())
    assert np.abs(got - want).max() < 4e-4               # float32 round-off: measured 4.6e-5 px
    assert field.exact_share < 0.05                      # measured 3.4 %


def test_adaptive_warp_of_a_hard_checker_is_within_1_over_256_of_the_exact():
    """A position error e per coordinate moves a bilinear sample by at most 2e times the largest
    step between neighbouring pixels; a 0/1 checker has steps of 1."""
    h, w = 180, 240
    y, x = np.mgrid[0:h, 0:w]
    checker = np.repeat((((x // 3) + (y // 3)) % 2).astype(np.float32)[..., None], 4, 2)
    src, dst = random_lines(w, h, 8, 11)
    spec = morph.MorphSpec("FEATURE", src, dst)
    exact = morph.MorphSpec("FEATURE", src, dst, tolerance=0.0)
    assert spec.tolerance == TOL
    got = morph.morph_frame(checker, checker[::-1].copy(), spec, 0.5, 0.4)
    want = morph.morph_frame(checker, checker[::-1].copy(), exact, 0.5, 0.4)
    err = np.abs(got - want).max()
    assert 0.0 < err <= 2 * TOL                      # measured 6.9e-4 (of a bound of 3.9e-3)


def test_supersampled_and_baked_maps_use_the_same_adaptive_field():
    img = morph_sample.to_float_image(np.random.default_rng(3).integers(0, 256, (90, 130, 4), np.uint8))
    src, dst = random_lines(130, 90, 5, 12)
    exact = morph_lines.feature_warp(img, src, dst, supersample=2)
    got = morph_lines.feature_warp(img, src, dst, supersample=2, tolerance=TOL)
    assert np.abs(got - exact).max() <= 2 * TOL      # random pixels, steps up to 1: measured 1.8e-4
    sx, sy = morph_lines.feature_source_coords(130, 90, src, dst, morph_lines.FieldParams(), TOL)
    ex, ey = morph_lines.feature_source_coords(130, 90, src, dst, morph_lines.FieldParams())
    assert max(np.abs(sx - ex).max(), np.abs(sy - ey).max()) <= TOL    # measured 0.21 of it
    assert not np.array_equal(sx, ex)                 # it did interpolate


class PolynomialPlan:
    """A stand-in FieldPlan whose field is sx = x + c (x - 50)⁴, sy = y (a line far off)."""

    count = 1
    dest_lines = np.array([[-500.0, -500.0, -400.0, -500.0]])

    def __init__(self, c: float) -> None:
        self.c = c

    def grid(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        sx = np.broadcast_to(x + self.c * (x - 50.0) ** 4, (y.size, x.size))
        return np.stack([sx, np.broadcast_to(y[:, None], (y.size, x.size))]).astype(np.float32)

    def points(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        return np.stack([px + self.c * (px - 50.0) ** 4, py]).astype(np.float32)


def test_the_estimate_bounds_the_four_point_error_of_a_quartic():
    """For x⁴ the fourth difference at spacing h is 24 c h⁴ and the four-point Lagrange error
    at mid-cell 0.5625 c h⁴ (closed form): the estimate, ERROR_FACTOR x 24 c h⁴, covers it."""
    c, h = 1e-4, morph_adaptive.SPACING
    field = morph_adaptive.AdaptiveField(PolynomialPlan(c), 100, 12, 0.5, 0.5, 1.0)
    assert not field.exact.any()                                 # the loose tolerance: all interpolated
    got = field.rows(0, 12)[0]
    x = np.arange(100) + 0.5
    err = np.abs(got - (x + c * (x - 50.0) ** 4)).max()
    assert err == pytest.approx(0.5625 * c * h ** 4, rel=0.02)    # measured within 0.23 %
    assert morph_adaptive.ERROR_FACTOR * 24 * c * h ** 4 > 2.5 * err   # measured 3.5x
    strict = morph_adaptive.AdaptiveField(PolynomialPlan(c), 100, 12, 0.5, 0.5, 0.9 * err)
    assert strict.exact.all()                                    # below the error: all exact
    # float32 of up to 675 px: measured 2.5e-5
    assert np.abs(strict.rows(0, 12)[0] - (x + c * (x - 50.0) ** 4)).max() < 1e-4


def test_rows_start_on_a_cell_row():
    """A band of rows is interpolated cell row by cell row: one starting inside a cell is refused."""
    src, dst = random_lines(64, 40, 2, 1)
    plan = morph_lines.FieldPlan(0.5 * (src + dst), [src, dst], morph_lines.FieldParams())
    field = morph_adaptive.AdaptiveField(plan, 64, 40, 0.5, 0.5, TOL)
    whole = field.rows(0, 40).copy()
    assert np.array_equal(field.rows(8, 13), whole[:, 8:13])
    for j0, j1 in ((2, 10), (8, 41), (12, 12)):
        with pytest.raises(ValueError, match="multiple of 4"):
            field.rows(j0, j1)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), 2.0, True, "fine"])
def test_bad_tolerances_are_refused_with_the_reason(bad):
    with pytest.raises(ValueError, match="tolerance"):
        morph.parse_spec({"method": "feature", "source_lines": [[0, 0, 10, 0]],
                          "target_lines": [[0, 1, 10, 1]], "tolerance": bad})


def test_the_tolerance_travels_through_the_json():
    data = {"method": "feature", "source_lines": [[0, 0, 10, 0]], "target_lines": [[0, 1, 10, 1]]}
    assert morph.parse_spec(data).tolerance == TOL
    spec = morph.parse_spec(dict(data, tolerance=0))
    assert spec.tolerance == 0.0
    assert morph.parse_spec(morph.spec_to_json(spec)).tolerance == 0.0


def test_baked_maps_reproduce_the_core_frame_bit_for_bit():
    """The maps the compositor reads (source_coords) come from the same two-warp field as the
    frame: looked up and dissolved, they give the core's frame exactly."""
    rng = np.random.default_rng(21)
    s = morph_sample.to_float_image(rng.integers(0, 256, (150, 230, 4), np.uint8))
    t = morph_sample.to_float_image(rng.integers(0, 256, (150, 230, 4), np.uint8))
    src, dst = random_lines(230, 150, 7, 22)
    spec = morph.MorphSpec("FEATURE", src, dst)
    (sx, sy), (tx, ty) = morph.source_coords(spec, 230, 150, 0.4)
    by_maps = morph.cross_dissolve(morph_sample.bilinear(s, sx, sy), morph_sample.bilinear(t, tx, ty), 0.7)
    assert np.array_equal(by_maps, morph.morph_frame(s, t, spec, 0.4, 0.7))

"""Barr's taper, twist and bend (core) against the course's literal formulas, scipy's rotations and geometry."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from keyanim_addon.core.deform import barr

RNG = np.random.default_rng(6)
POINTS = RNG.uniform(-2.0, 2.0, size=(500, 3))
UNIT = np.eye(3)


def course_bend(p: np.ndarray, k: float, y0: float, y_min: float, y_max: float) -> np.ndarray:
    """Section 10's bend along y toward z, typed in as printed (with 1/k), independent of the core."""
    x, y, z = p.T
    yc = np.where(y <= y_min, y_min, np.where(y >= y_max, y_max, y))
    th = k * (yc - y0)
    s, c = np.sin(th), np.cos(th)
    Y = -s * (z - 1 / k) + y0
    Z = c * (z - 1 / k) + 1 / k
    Y = Y + np.where(y < y_min, c * (y - y_min), 0) + np.where(y > y_max, c * (y - y_max), 0)
    Z = Z + np.where(y < y_min, s * (y - y_min), 0) + np.where(y > y_max, s * (y - y_max), 0)
    return np.column_stack([x, Y, Z])


@pytest.mark.parametrize("k,y0", [(0.7, 0.0), (1.3, 0.4), (-0.9, -0.5), (2.0, 1.0)])
def test_bend_equals_course_formula_in_and_outside_the_region(k: float, y0: float) -> None:
    got = barr.bend(POINTS, curvature=k, center=y0, lower=-1.0, upper=1.2)
    want = course_bend(POINTS, k, y0, -1.0, 1.2)
    err = np.abs(got - want).max()
    assert err < 1e-12, err  # measured 9e-16
    below, above = POINTS[:, 1] < -1.0, POINTS[:, 1] > 1.2
    assert below.sum() > 50 and above.sum() > 50


def test_bend_maps_the_centre_line_onto_its_circle_at_unit_speed() -> None:
    k, y0 = 1.5, 0.25
    y = np.linspace(-1.0, 1.0, 201)
    line = np.column_stack([np.zeros_like(y), y, np.zeros_like(y)])
    out = barr.bend(line, curvature=k, center=y0, lower=-1.0, upper=1.0)
    radius = np.hypot(out[:, 1] - y0, out[:, 2] - 1 / k)
    assert np.abs(radius - 1 / k).max() < 1e-14
    chord_angle = 2 * np.arcsin(np.linalg.norm(np.diff(out, axis=0), axis=1) * k / 2)
    assert np.abs(chord_angle / k - np.diff(y)).max() < 1e-14  # arc length between samples = y spacing
    at_centre = barr.bend(np.array([[0.3, y0, 0.0]]), curvature=k, center=y0, lower=-1.0, upper=1.0)
    assert np.abs(at_centre - [0.3, y0, 0.0]).max() < 1e-15


def test_bend_moves_the_parts_outside_the_region_rigidly() -> None:
    k = 1.1
    for part in (POINTS[POINTS[:, 1] > 1.0], POINTS[POINTS[:, 1] < -1.0]):
        out = barr.bend(part, curvature=k, lower=-1.0, upper=1.0)
        d_in = np.linalg.norm(part[:, None] - part[None], axis=2)
        d_out = np.linalg.norm(out[:, None] - out[None], axis=2)
        assert np.abs(d_in - d_out).max() < 1e-13


def test_bend_with_zero_curvature_is_the_identity_and_the_limit_of_small_curvature() -> None:
    assert np.array_equal(barr.bend(POINTS, curvature=0.0), POINTS)
    assert np.array_equal(barr.bend(POINTS, curvature=2.0, factor=0.0), POINTS)
    err = np.abs(barr.bend(POINTS, curvature=1e-9) - POINTS).max()
    assert err < 1e-8, err  # no 1/k cancellation: measured 2e-9 (about k * |p|^2)


@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
def test_twist_equals_scipy_rotation_about_the_axis(axis: str) -> None:
    rate, factor, lo, up = 0.8, 0.75, -1.0, 1.5
    k = barr.axis_index(axis)
    got = barr.twist(POINTS, rate=rate, factor=factor, lower=lo, upper=up, axis=axis)
    theta = factor * rate * np.clip(POINTS[:, k], lo, up)
    want = Rotation.from_rotvec(theta[:, None] * UNIT[k]).apply(POINTS)
    err = np.abs(got - want).max()
    assert err < 1e-14, err


@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
def test_taper_scales_the_distance_to_the_axis_by_r(axis: str) -> None:
    slope, lo, up = 0.4, -1.5, 1.0
    k = barr.axis_index(axis)
    got = barr.taper(POINTS, slope=slope, lower=lo, upper=up, axis=axis)
    r = 1 + slope * np.clip(POINTS[:, k], lo, up)
    radial_in = np.delete(POINTS, k, axis=1)
    radial_out = np.delete(got, k, axis=1)
    assert np.abs(radial_out - r[:, None] * radial_in).max() < 1e-15
    assert np.array_equal(got[:, k], POINTS[:, k])


def test_profiles_reshape_the_linear_profile() -> None:
    lo, up = -1.0, 2.0
    identity = barr.twist(POINTS, rate=0.9, lower=lo, upper=up, profile=lambda w: w)
    assert np.abs(identity - barr.twist(POINTS, rate=0.9, lower=lo, upper=up)).max() < 1e-14
    got = barr.taper(POINTS, slope=0.5, factor=0.8, lower=lo, upper=up, profile=lambda w: w ** 2)
    w = (np.clip(POINTS[:, 2], lo, up) - lo) / (up - lo)
    r = 1 + 0.8 * 0.5 * (lo + (up - lo) * w ** 2)
    assert np.abs(got[:, :2] - r[:, None] * POINTS[:, :2]).max() < 1e-15
    bent = barr.bend(POINTS, curvature=0.6, lower=lo, upper=up, profile=lambda w: w)
    assert np.abs(bent - barr.bend(POINTS, curvature=0.6, lower=lo, upper=up)).max() < 1e-14


def test_course_factor_curves_in_space_and_time() -> None:
    """Θ = Θ0 f_w(w) f_t(t) with lower = 0: factor carries f_t, the profile f_w, rate * upper is Θ0."""
    theta0, f_t = 1.2, 0.35
    f_w = lambda w: np.sin(np.pi * w / 2)  # noqa: E731
    pts = np.column_stack([np.ones(50), np.zeros(50), np.linspace(0.0, 3.0, 50)])
    got = barr.twist(pts, rate=theta0 / 3.0, factor=f_t, lower=0.0, upper=3.0, profile=f_w)
    angle = np.arctan2(got[:, 1], got[:, 0])
    assert np.abs(angle - theta0 * f_w(pts[:, 2] / 3.0) * f_t).max() < 1e-15


def test_strength_and_falloff_mix_rest_and_deformed_points() -> None:
    full = barr.twist(POINTS, rate=1.0)
    half = barr.twist(POINTS, rate=1.0, strength=np.full(len(POINTS), 0.5))
    assert np.abs(half - (POINTS + full) / 2).max() < 1e-15
    assert np.array_equal(barr.twist(POINTS, rate=1.0, strength=0.0), POINTS)
    w = barr.falloff_weight(np.array([0.0, 1.0, 1.25, 1.5, 2.0, -1.5, -3.0]), -1.0, 1.0, 0.5)
    assert np.allclose(w, [1, 1, 0.5, 0, 0, 0, 0], atol=1e-15)
    far = POINTS[np.abs(POINTS[:, 2]) > 1.5]
    assert np.array_equal(barr.taper(far, slope=0.7, falloff=0.5), far)


def test_check_parameters_accepts_good_input() -> None:
    barr.check_parameters("BEND", -1.0, 1.0, falloff=0.2, axis="X", curvature=0.5, center=0.1, factor=0.0)


def test_signed_volume_against_scipy_convex_hull() -> None:
    pts = RNG.normal(size=(300, 3))
    hull = ConvexHull(pts)
    tris = hull.simplices.copy()
    centre = pts[hull.vertices].mean(axis=0)
    normals = np.cross(pts[tris[:, 1]] - pts[tris[:, 0]], pts[tris[:, 2]] - pts[tris[:, 0]])
    flip = np.einsum("ij,ij->i", normals, pts[tris[:, 0]] - centre) < 0
    tris[flip] = tris[flip][:, ::-1]
    assert abs(barr.signed_volume(pts, tris) - hull.volume) < 1e-12 * hull.volume


@pytest.mark.parametrize("call,reason", [
    (lambda: barr.taper(POINTS, 0.1, lower=1.0, upper=1.0), "lower bound"),
    (lambda: barr.twist(POINTS, 0.1, lower=2.0, upper=1.0), "lower bound"),
    (lambda: barr.bend(np.zeros((0, 3)), 1.0), "empty"),
    (lambda: barr.bend(POINTS, 1.0, axis="W"), "axis"),
    (lambda: barr.bend(POINTS, float("nan")), "finite"),
    (lambda: barr.taper(POINTS[:, :2], 0.1), "shape"),
    (lambda: barr.twist(POINTS, 0.1, strength=np.ones(3)), "strength"),
    (lambda: barr.twist(POINTS, 0.1, falloff=-1.0), "falloff"),
    (lambda: barr.twist(np.full((2, 3), np.inf), 0.1), "NaN or infinite"),
    (lambda: barr.taper(POINTS, 0.1, profile=lambda w: w[:3]), "one value"),
    (lambda: barr.check_parameters("BEND", -1.0, 1.0, curvature=0.0), "curvature 0"),
    (lambda: barr.check_parameters("TAPER", 1.0, -1.0), "lower bound"),
    (lambda: barr.check_parameters("SQUASH", -1.0, 1.0), "deformer type"),
    (lambda: barr.check_parameters("TWIST", -1.0, 1.0, rate=float("inf")), "rate must be finite"),
    (lambda: barr.check_parameters("TWIST", -1.0, 1.0, falloff=-0.1), "falloff"),
])
def test_bad_input_raises_value_error_with_the_reason(call, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        call()

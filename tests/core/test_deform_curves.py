"""Refining curves for a deformation (core): de Casteljau halves and Boehm knot insertion leave the rest curve
identical (1e-12, against the unrefined curve and a closed-form circle), and bring the curve of the deformed
control points within the tolerance of the exactly deformed curve (Barr's bend and twist)."""

from __future__ import annotations

import numpy as np
import pytest

from keyanim_addon.core.deform import barr, curves

RNG = np.random.default_rng(11)
S2 = np.sqrt(0.5)


def bend(p: np.ndarray) -> np.ndarray:
    return barr.bend(p, curvature=1.5, lower=-1.0, upper=1.0)


def twist(p: np.ndarray) -> np.ndarray:
    return barr.twist(p, rate=2.0, lower=-1.0, upper=1.0)


LINE = np.array([[[0.3, -1.0, 0.2], [0.3, -0.2, 0.5], [0.3, 0.4, -0.3], [0.3, 1.0, 0.1]]])
"""One cubic Bézier segment running along y through the bend region."""
HELIX = np.array([[[0.5, 0.0, -1.0], [0.5, 0.3, -0.3], [0.2, 0.5, 0.3], [0.0, 0.5, 1.0]],
                  [[0.0, 0.5, 1.0], [-0.2, 0.5, 1.2], [-0.4, 0.4, 1.3], [-0.5, 0.3, 1.4]]])


def test_de_casteljau_halves_match_the_closed_form_for_a_cubic() -> None:
    p = RNG.normal(size=(1, 4, 3))
    left, right = curves.de_casteljau_split(p)
    p0, p1, p2, p3 = p[0]
    want_left = [p0, (p0 + p1) / 2, (p0 + 2 * p1 + p2) / 4, (p0 + 3 * p1 + 3 * p2 + p3) / 8]
    want_right = [(p0 + 3 * p1 + 3 * p2 + p3) / 8, (p1 + 2 * p2 + p3) / 4, (p2 + p3) / 2, p3]
    assert np.abs(left[0] - want_left).max() < 1e-15 and np.abs(right[0] - want_right).max() < 1e-15


@pytest.mark.parametrize("deform,segments", [(bend, LINE), (twist, HELIX)])
@pytest.mark.parametrize("tol", [1e-2, 1e-4])
def test_bezier_refinement_keeps_the_rest_curve_and_reaches_the_tolerance(deform, segments, tol) -> None:
    before = curves.bezier_deviation(segments, deform).max()
    got = curves.refine_bezier(segments, deform, tol)
    assert before > 5 * tol and got.error <= tol
    assert len(got.segments) > len(segments)
    # Identical rest curve: every refined segment is its original on [t0, t1].
    s = np.linspace(0, 1, 7)
    for seg, o, (t0, t1) in zip(got.segments, got.origin, got.spans):
        want = curves.bezier_points(segments[o:o + 1], t0 + s * (t1 - t0))[0]
        assert np.abs(curves.bezier_points(seg[None], s)[0] - want).max() < 1e-12
    # Consecutive segments join (the curve stays one curve) and cover each original once.
    assert np.abs(got.segments[1:, 0] - got.segments[:-1, -1]).max() < 1e-12
    # Denser than the samples it used, the deformed control points stay close to the exact curve.
    dense = curves.bezier_deviation(got.segments, deform, samples=200).max()
    assert dense <= 1.05 * tol, dense / tol


def test_an_undeformed_bezier_curve_is_left_identical() -> None:
    got = curves.refine_bezier(HELIX, lambda p: p.copy(), 1e-9)
    assert np.array_equal(got.segments, HELIX)


def quarter_circles() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unit circle in z = 0 as a rational quadratic NURBS of four arcs (weights 1, √½, 1)."""
    control = np.array([[1, 0, 0], [1, 1, 0], [0, 1, 0], [-1, 1, 0], [-1, 0, 0], [-1, -1, 0], [0, -1, 0],
                        [1, -1, 0], [1, 0, 0]], float)
    weights = np.array([1, S2, 1, S2, 1, S2, 1, S2, 1])
    knots = np.array([0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 4], float)
    return control, weights, knots


def test_the_nurbs_circle_is_a_circle_before_and_after_knot_insertion() -> None:
    c, w, k = quarter_circles()
    u = RNG.uniform(0, 4, 500)
    assert np.abs(np.linalg.norm(curves.nurbs_points(c, w, k, 2, u), axis=1) - 1).max() < 1e-15
    c2, w2, k2 = curves.insert_knot(c, w, k, 2, 1.3)
    c2, w2, k2 = curves.insert_knot(c2, w2, k2, 2, 2.71)
    err = np.abs(curves.nurbs_points(c2, w2, k2, 2, u) - curves.nurbs_points(c, w, k, 2, u)).max()
    assert len(c2) == 11 and err < 1e-12, err


@pytest.mark.parametrize("tol", [1e-2, 1e-4])
def test_nurbs_refinement_keeps_the_rest_curve_and_reaches_the_tolerance(tol: float) -> None:
    c, w, k = quarter_circles()
    c = c * [0.5, 1.0, 1.0] + [0.0, 0.0, 0.2]  # an ellipse across the bend region
    u = RNG.uniform(0, 4, 400)
    before = curves.nurbs_deviation(c, w, k, 2, bend)[1].max()
    got = curves.refine_nurbs(c, w, k, 2, bend, tol)
    assert before > 5 * tol and got.error <= tol and got.inserted > 0
    same = np.abs(curves.nurbs_points(got.control, got.weights, got.knots, 2, u) - curves.nurbs_points(c, w, k, 2, u))
    assert same.max() < 1e-12, same.max()
    dense = curves.nurbs_deviation(got.control, got.weights, got.knots, 2, bend, samples=200)[1].max()
    assert dense <= 1.05 * tol, dense / tol


def test_an_undeformed_nurbs_is_left_identical() -> None:
    c, w, k = quarter_circles()
    got = curves.refine_nurbs(c, w, k, 2, lambda p: p.copy(), 1e-9)
    assert got.inserted == 0 and np.array_equal(got.control, c) and np.array_equal(got.knots, k)


@pytest.mark.parametrize("tol", [0.0, -1.0, 1e-18])
def test_a_tolerance_at_or_below_float_precision_is_refused(tol: float) -> None:
    with pytest.raises(ValueError, match="above float precision"):
        curves.refine_bezier(LINE, bend, tol)
    with pytest.raises(ValueError, match="above float precision"):
        curves.refine_nurbs(*quarter_circles(), 2, bend, tol)


def test_bad_curves_are_refused_with_the_reason() -> None:
    c, w, k = quarter_circles()
    with pytest.raises(ValueError, match="non-decreasing knots"):
        curves.refine_nurbs(c, w, k[:-1], 2, bend, 1e-3)
    with pytest.raises(ValueError, match="positive"):
        curves.refine_nurbs(c, -w, k, 2, bend, 1e-3)
    with pytest.raises(ValueError, match="inside the domain"):
        curves.insert_knot(c, w, k, 2, 4.0)
    with pytest.raises(ValueError, match="degree \\+ 1"):
        curves.refine_bezier(np.zeros((1, 1, 3)), bend, 1e-3)

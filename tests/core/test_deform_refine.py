"""Refinement for a deformation (core): the refined mesh keeps the rest surface exactly, stays closed, and its
deformed form is within the tolerance of the exactly deformed rest surface (Barr's bend, checked on a denser
lattice than the refinement uses), with fewer vertices than uniform subdivision reaching the same tolerance."""

from __future__ import annotations

import numpy as np
import pytest

from keyanim_addon.core.deform import barr, refine

from .test_deform_quality import box_mesh

CUBE = box_mesh([-1.0, 1.0], [-1.0, 1.0], [-1.0, 1.0])  # the 8-vertex cube, 12 triangles


def bend(p: np.ndarray) -> np.ndarray:
    return barr.bend(p, curvature=1.2, lower=-1.0, upper=1.0)


def closed(t: np.ndarray) -> bool:
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


@pytest.mark.parametrize("tol,max_ratio", [(1e-2, 0.40), (1e-3, 0.30)])
def test_a_bent_8_vertex_cube_becomes_a_real_bend_within_tolerance(tol: float, max_ratio: float) -> None:
    p, t = CUBE
    got = refine.refine(p, t, bend, tol)
    assert got.error <= tol
    dense = refine.surface_error(got.points, got.triangles, bend, order=12)
    assert dense <= 1.05 * tol, dense / tol  # measured 0.996 and 0.989 of the tolerance
    assert refine.surface_error(p, t, bend) > 50 * tol  # the 8 vertices alone: a straight box
    # The rest shape is unchanged: every new vertex on the cube's surface, the volume exact, the mesh closed.
    assert np.allclose(np.abs(got.points).max(axis=1), 1.0, atol=1e-15, rtol=0)
    assert barr.signed_volume(got.points, got.triangles) == pytest.approx(8.0, rel=1e-13)
    assert closed(got.triangles)
    uniform = refine.uniform(p, t, bend, tol)
    assert uniform.error <= tol
    ratio = len(got.points) / len(uniform.points)
    assert ratio < max_ratio, ratio  # measured 554/1538 = 0.36 and 6438/24578 = 0.26


def test_uniform_subdivision_stops_at_the_first_level_within_tolerance() -> None:
    p, t = CUBE
    u = refine.uniform(p, t, bend, 1e-2)
    coarser = (p, t)
    for _ in range(u.passes - 1):
        e, te = refine._edges(coarser[1])
        coarser = refine.split(coarser[0], coarser[1], np.ones(len(e), dtype=bool), e, te)[:2]
    assert refine.surface_error(*coarser, bend) > 1e-2 >= u.error


def test_a_local_bend_of_a_long_slab_refines_only_where_it_bends() -> None:
    p, t = box_mesh([-0.2, 0.2], [-3.0, 3.0], [-0.2, 0.2])
    local = lambda x: barr.bend(x, curvature=2.0, lower=-0.5, upper=0.5)  # noqa: E731
    got = refine.refine(p, t, local, 1e-2)
    uniform = refine.uniform(p, t, local, 1e-2)
    assert refine.surface_error(got.points, got.triangles, local, order=12) <= 1.05e-2
    ratio = len(got.points) / len(uniform.points)
    assert ratio < 0.03, ratio  # measured 538 / 24578 = 0.022
    new = got.points[len(p):]
    near = np.abs(new[:, 1]) <= 0.5 + 0.1
    assert near.mean() > 0.85, near.mean()  # the rest halve the long edges on the way in (measured 0.88)


def test_an_undeformed_mesh_is_left_identical() -> None:
    p, t = CUBE
    got = refine.refine(p, t, lambda x: x.copy(), 1e-6)
    assert got.passes == 0 and np.array_equal(got.points, p) and np.array_equal(got.triangles, t)


def test_chordal_error_of_a_bent_edge_is_the_sagitta() -> None:
    # An edge along y in -1..1 at z = 0 bent with k = 1 becomes an arc of radius 1 through 2 rad:
    # its chord's largest distance from the arc, at the midpoint, is the sagitta 1 - cos(1).
    p = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    err = refine.chordal_errors(p, np.array([[0, 1]]), lambda x: barr.bend(x, curvature=1.0, lower=-1, upper=1),
                                samples=1)
    assert abs(err[0] - (1 - np.cos(1.0))) < 1e-15


@pytest.mark.parametrize("tol", [0.0, -1.0, 1e-17, float("nan")])
def test_a_tolerance_at_or_below_float_precision_is_refused(tol: float) -> None:
    with pytest.raises(ValueError, match="above float precision"):
        refine.refine(*CUBE, bend, tol)


def test_too_many_vertices_are_refused_with_the_figure() -> None:
    with pytest.raises(ValueError, match="more than 100 vertices"):
        refine.refine(*CUBE, bend, 1e-4, max_vertices=100)

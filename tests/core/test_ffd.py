"""Core FFD/EFFD tests: closed forms, scipy's Bernstein polynomials, and self-consistency laws."""

import numpy as np
import pytest
from scipy.interpolate import BPoly
from scipy.spatial.transform import Rotation

from keyanim_addon.core.deform import ffd as F

RNG = np.random.default_rng(7)


def rotated_box() -> F.Box:
    """A rotated, sheared box with unequal edges, so no axis-aligned shortcut can pass by accident."""
    rot = Rotation.from_euler("xyz", [20, -35, 50], degrees=True).as_matrix()
    axes = np.array([[2.0, 0.0, 0.0], [0.3, 1.2, 0.0], [0.1, -0.2, 0.8]]) @ rot.T
    return F.Box(origin=[0.5, -1.0, 2.0], axes=axes)


def inside_points(box: F.Box, n: int = 400) -> np.ndarray:
    """Random points inside the box, plus its 8 corners."""
    stu = np.vstack([RNG.random((n, 3)), np.array(np.meshgrid([0, 1], [0, 1], [0, 1])).reshape(3, -1).T])
    return box.origin + stu @ box.axes


def test_bernstein_matches_scipy_bpoly():
    x = np.linspace(0, 1, 101)
    for n in range(1, F.MAX_DEGREE + 1):
        coeffs = RNG.normal(size=n + 1)
        ref = BPoly(coeffs[:, None], [0, 1])(x)
        assert np.abs(F.bernstein(n, x) @ coeffs - ref).max() < 1e-13
        dref = BPoly(coeffs[:, None], [0, 1]).derivative()(x)
        assert np.abs(F.bernstein_derivative(n, x) @ coeffs - dref).max() < 1e-11


def test_local_coordinates_invert_the_box_map():
    box = rotated_box()
    stu = RNG.random((300, 3)) * 1.4 - 0.2
    got = F.local_coordinates(box.origin + stu @ box.axes, box)
    assert np.abs(got - stu).max() < 1e-13


@pytest.mark.parametrize("degrees", [(d, d, d) for d in range(1, F.MAX_DEGREE + 1)] + [(1, 3, 5), (4, 2, 1)])
def test_undeformed_lattice_is_identity(degrees):
    box = rotated_box()
    pts = inside_points(box)
    assert np.abs(F.ffd(pts, box, F.lattice_points(box, degrees), degrees) - pts).max() < 1e-13


def test_matches_triple_bernstein_sum_from_scipy():
    """X = sum B_i(s) B_j(t) B_k(u) P_ijk evaluated axis by axis with scipy's BPoly."""
    box, deg = rotated_box(), (2, 3, 4)
    ctrl = F.lattice_points(box, deg) + RNG.normal(scale=0.2, size=(60, 3))
    pts = inside_points(box, 50)
    stu = F.local_coordinates(pts, box)
    grid = ctrl.reshape(5, 4, 3, 3).transpose(2, 1, 0, 3)  # (i, j, k, xyz)
    ref = np.empty_like(pts)
    for p, (s, t, u) in enumerate(stu):
        over_k = BPoly(np.moveaxis(grid, 2, 0).reshape(5, -1)[:, None, :], [0, 1])(u).reshape(3, 4, 3)
        over_j = BPoly(np.moveaxis(over_k, 1, 0).reshape(4, -1)[:, None, :], [0, 1])(t).reshape(3, 3)
        ref[p] = BPoly(over_j[:, None, :], [0, 1])(s)
    err = np.abs(F.ffd(pts, box, ctrl, deg) - ref).max()
    assert err < 1e-12, err


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_degree_elevation_keeps_the_deformation(axis):
    box, deg = rotated_box(), (2, 3, 1)
    ctrl = F.lattice_points(box, deg) + RNG.normal(scale=0.3, size=(3 * 4 * 2, 3))
    pts = inside_points(box)
    up, up_deg = F.elevate(ctrl, deg, axis)
    assert up_deg[axis] == deg[axis] + 1
    assert np.abs(F.ffd(pts, box, up, up_deg) - F.ffd(pts, box, ctrl, deg)).max() < 1e-13


def test_linear_precision_affine_lattice_gives_affine_map():
    box, deg = rotated_box(), (3, 2, 4)
    a = np.array([[1.2, 0.3, -0.1], [0.0, 0.9, 0.4], [0.2, -0.3, 1.1]])
    b = np.array([0.3, -2.0, 0.7])
    ctrl = F.lattice_points(box, deg) @ a.T + b
    pts = inside_points(box)
    assert np.abs(F.ffd(pts, box, ctrl, deg) - (pts @ a.T + b)).max() < 1e-12


def test_points_on_faces_move_and_outside_points_do_not():
    box, deg = rotated_box(), (3, 3, 3)
    ctrl = F.lattice_points(box, deg) + 0.25  # a translation: every inside point moves by 0.25
    stu = np.array([[0, 0.5, 0.5], [1, 0.2, 0.3], [0.4, 0, 1], [1, 1, 1],
                    [-0.5e-6, 0.5, 0.5], [1 + 0.5e-6, 0.5, 0.5]])
    on_faces = box.origin + stu @ box.axes
    moved = F.ffd(on_faces, box, ctrl, deg)
    assert np.abs(moved - on_faces - 0.25).max() < 1e-12
    outside = box.origin + np.array([[-0.01, 0.5, 0.5], [0.5, 1.2, 0.5], [2.0, 2.0, -1.0]]) @ box.axes
    assert np.array_equal(F.ffd(outside, box, ctrl, deg), outside)
    assert np.abs(F.ffd(outside, box, ctrl, deg, extend=True) - outside - 0.25).max() < 1e-12


def test_extend_is_continuous_across_the_faces():
    box, deg = rotated_box(), (3, 3, 3)
    ctrl = F.lattice_points(box, deg) + RNG.normal(scale=0.2, size=(64, 3))
    eps = 1e-7
    stu = np.array([[1.0, 0.3, 0.6], [0.2, 0.0, 0.7], [0.5, 0.5, 1.0]])
    normal_dir = np.array([[1, 0, 0], [0, -1, 0], [0, 0, 1]])
    inner = box.origin + (stu - eps * normal_dir) @ box.axes
    outer = box.origin + (stu + eps * normal_dir) @ box.axes
    jump = np.abs(F.ffd(outer, box, ctrl, deg, extend=True) - F.ffd(inner, box, ctrl, deg)).max()
    assert jump < 20 * eps


def test_factor_and_w_curve_scale_the_displacement():
    box, deg = rotated_box(), (2, 2, 2)
    ctrl = F.lattice_points(box, deg) + RNG.normal(scale=0.2, size=(27, 3))
    pts = inside_points(box)
    full = F.ffd(pts, box, ctrl, deg) - pts
    w = F.local_coordinates(pts, box)[:, 2]
    half = F.ffd(pts, box, ctrl, deg, factor=0.5, w_curve=lambda x: x * x) - pts
    assert np.abs(half - full * (0.5 * w * w)[:, None]).max() < 1e-12


def test_lattice_indices_are_first_axis_fastest():
    idx = F.lattice_indices((1, 2, 3))
    assert idx.shape == (24, 3)
    assert idx[:3].tolist() == [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    assert idx[6].tolist() == [0, 0, 1]


def test_fit_box_pads_and_gives_flat_objects_volume():
    plane = np.array([[-1, -2, 0], [1, 2, 0], [1, -2, 0]], dtype=float)
    box = F.fit_box(plane, padding=0.1)
    assert np.allclose(box.origin, [-1.4, -2.4, -0.4])
    assert np.allclose(np.diag(box.axes), [2.8, 4.8, 0.8])
    flat = F.fit_box(plane, padding=0.0)
    assert np.isclose(flat.axes[2, 2], 0.4)


@pytest.mark.parametrize("call, message", [
    (lambda: F.Box([0, 0, 0], [[1, 0, 0], [0, 0, 0], [0, 0, 1]]), "zero size"),
    (lambda: F.Box([0, 0, 0], [[1, 0, 0], [0, 1, 0], [1, 1, 0]]), "coplanar"),
    (lambda: F.ffd(np.zeros((1, 3)), F.Box([0, 0, 0], np.eye(3)), np.zeros((7, 3)), (1, 1, 1)), "needs 8"),
    (lambda: F.ffd(np.zeros((1, 3)), F.Box([0, 0, 0], np.eye(3)), np.zeros((8, 3)), (1, 1, 9)), "outside 1..8"),
    (lambda: F.ffd(np.zeros((1, 2)), F.Box([0, 0, 0], np.eye(3)), np.zeros((8, 3)), (1, 1, 1)), "shape"),
    (lambda: F.fit_box(np.zeros((4, 3))), "coincide"),
])
def test_bad_input_raises_with_reason(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# --- extended FFD ---

def cylinder_points(n: int, radius: float = 1.0, height: float = 2.0) -> tuple[np.ndarray, ...]:
    """Random points inside 0.99 of a cylinder's radius (the cubic arcs are within 2.7e-4 of the circle)."""
    r = np.sqrt(RNG.random(n)) * 0.99 * radius
    phi = RNG.random(n) * 2 * np.pi
    z = RNG.random(n) * height
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z]), r, z


def test_cylinder_coordinates_by_newton_are_radius_and_height():
    lat = F.cylinder_lattice([0, 0, 0], 1.0, 2.0, sectors=4)
    pts, r, z = cylinder_points(3000)
    co = F.effd_coordinates(pts, lat)
    assert co.converged.all() and (co.cell >= 0).all()
    assert np.abs(co.stu[:, 2] - z / 2).max() < 1e-9
    # s = r / |arc(t)|; a 90 degree cubic arc deviates at most 2.7e-4 from the unit circle
    assert np.abs(co.stu[:, 0] - r).max() < 2.8e-4
    assert np.abs(F.effd(pts, lat, lat.points, coords=co) - pts).max() == 0.0


def test_points_on_the_cylinder_axis_are_located():
    """The axis is a collapsed face (the Jacobian is singular there): Newton must still settle."""
    lat = F.cylinder_lattice([1e-8, -2e-8, 0.0], 1.0, 2.0, sectors=5)
    axis = np.array([[0.0, 0.0, z] for z in (0.0, 0.3, 1.0, 2.0)] + [[1e-9, 0.0, 0.5]])
    co = F.effd_coordinates(axis, lat)
    assert co.converged.all() and (co.cell >= 0).all()
    assert np.abs(co.stu[:, 0]).max() < 1e-6
    assert np.abs(co.stu[:, 2] - axis[:, 2] / 2).max() < 1e-9
    moved = lat.points + [0.1, 0.2, 0.3]
    assert np.abs(F.effd(axis, lat, moved, coords=co) - axis - [0.1, 0.2, 0.3]).max() < 1e-12


def test_cylinder_radial_scale_and_rigid_motion_are_exact():
    lat = F.cylinder_lattice([0.5, -0.2, 1.0], 1.5, 1.0, sectors=6, radial_degree=2, height_degree=2)
    pts, _, _ = cylinder_points(1000, 1.5, 1.0)
    pts += [0.5, -0.2, 1.0]
    co = F.effd_coordinates(pts, lat)
    centre = np.array([0.5, -0.2, 0.0])
    scaled = (lat.points - centre) * [1.5, 1.5, 1.0] + centre
    ref = (pts - centre) * [1.5, 1.5, 1.0] + centre
    assert np.abs(F.effd(pts, lat, scaled, coords=co) - ref).max() < 1e-9
    rot = Rotation.from_rotvec([0.3, -0.5, 0.8]).as_matrix()
    moved = lat.points @ rot.T + [1, 2, 3]
    assert np.abs(F.effd(pts, lat, moved, coords=co) - (pts @ rot.T + [1, 2, 3])).max() < 1e-9


def test_cylinder_outside_points_are_left_alone():
    lat = F.cylinder_lattice([0, 0, 0], 1.0, 1.0, sectors=4)
    far = np.array([[3.0, 0, 0.5], [0, 0, 1.5], [0.8, 0.8, 0.5]])  # the last is outside the radius
    co = F.effd_coordinates(far, lat)
    assert (co.cell == -1).all() and co.converged.all()
    assert np.array_equal(F.effd(far, lat, lat.points * 2.0, coords=co), far)


def test_non_converged_points_are_reported_and_unchanged():
    lat = F.cylinder_lattice([0, 0, 0], 1.0, 1.0, sectors=4)
    pts, _, _ = cylinder_points(200, 1.0, 1.0)
    co = F.effd_coordinates(pts, lat, max_iter=1)
    assert len(co.failed) > 0
    out = F.effd(pts, lat, lat.points * 2.0, coords=co)
    assert np.array_equal(out[co.failed], pts[co.failed])


def test_joined_boxes_newton_matches_projection_and_per_box_ffd():
    box = F.Box([0, 0, 0], [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 0.5]])
    lat = F.joined_lattice(box, 2.0, (2, 3, 2))
    second = F.Box([1.0, 0, 0], [[2.0, 0, 0], [0, 1.0, 0], [0, 0, 0.5]])
    pts = RNG.random((800, 3)) * [3.0, 1.0, 0.5]
    co = F.effd_coordinates(pts, lat)
    assert co.converged.all() and (co.cell >= 0).all()
    in_a = co.cell == 0
    assert np.abs(co.stu[in_a] - F.local_coordinates(pts[in_a], box)).max() < 1e-9
    assert np.abs(co.stu[~in_a] - F.local_coordinates(pts[~in_a], second)).max() < 1e-9
    ctrl = lat.points + RNG.normal(scale=0.1, size=lat.points.shape)
    out = F.effd(pts, lat, ctrl, coords=co)
    ref = np.where(in_a[:, None],
                   F.ffd(pts, box, ctrl[lat.cells[0]].transpose(2, 1, 0, 3).reshape(-1, 3), (2, 3, 2)),
                   F.ffd(pts, second, ctrl[lat.cells[1]].transpose(2, 1, 0, 3).reshape(-1, 3), (2, 3, 2)))
    assert np.abs(out - ref).max() < 1e-9


def test_join_is_c0_always_and_c1_after_join_c1():
    box = F.Box([0, 0, 0], [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    lat = F.joined_lattice(box, 0.5, (3, 2, 2))
    ctrl = lat.points + RNG.normal(scale=0.1, size=lat.points.shape)
    h = 1e-5
    yz = RNG.random((50, 2))
    at = lambda x: np.column_stack([np.full(50, x), yz])  # noqa: E731

    def jumps(c: np.ndarray) -> tuple[float, float]:
        f = lambda x: F.effd(at(x), lat, c)  # noqa: E731
        gap = np.abs(f(1 - 1e-9) - f(1 + 1e-9)).max()
        slope_a = (f(1 - h) - f(1 - 2 * h)) / h
        slope_b = (f(1 + 2 * h) - f(1 + h)) / h
        return gap, np.abs(slope_a - slope_b).max()

    gap, kink = jumps(ctrl)
    assert gap < 1e-8 and kink > 0.05
    gap, kink = jumps(F.join_c1(lat, ctrl))
    assert gap < 1e-8 and kink < 1e-3


def test_join_c1_is_the_displacement_blend_the_node_group_uses():
    """join_c1 keeps the rest lattice and acts on displacements alone: the face gets h_b/(h_a+h_b) of
    its left neighbour's displacement plus h_a/(h_a+h_b) of its right one (unequal boxes), and applying
    it twice changes nothing. The "KeyAnim EFFD" group blends cage displacements this way."""
    box = rotated_box()
    lat = F.joined_lattice(box, 0.7, (3, 2, 2))
    assert np.abs(F.join_c1(lat, lat.points) - lat.points).max() < 1e-13
    delta = RNG.normal(scale=0.2, size=lat.points.shape)
    smooth = F.join_c1(lat, lat.points + delta)
    face, left, right = lat.cells[0, 3].ravel(), lat.cells[0, 2].ravel(), lat.cells[1, 1].ravel()
    h_a, h_b = np.linalg.norm(box.axes[0]) / 3, 0.7 / 3
    blend = (h_b * delta[left] + h_a * delta[right]) / (h_a + h_b)
    assert np.abs(smooth[face] - lat.points[face] - blend).max() < 1e-13
    others = np.setdiff1d(np.arange(len(delta)), face)
    assert np.array_equal(smooth[others], (lat.points + delta)[others])
    assert np.abs(F.join_c1(lat, smooth) - smooth).max() < 1e-13


def test_folded_cell_is_rejected():
    lat = F.cylinder_lattice([0, 0, 0], 1.0, 1.0, sectors=4)
    bad = lat.points.copy()
    bad[lat.cells[0, 1, 1:3, :].ravel()] *= [-1, -1, 1]  # pull a wedge's inner ring through the axis
    folded = F.CellLattice(lat.kind, bad, lat.cells, lat.degrees, lat.sectors)
    with pytest.raises(ValueError, match="not invertible"):
        F.effd_coordinates(np.zeros((1, 3)), folded)

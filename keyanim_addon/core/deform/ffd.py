"""Free-form deformation: Sederberg-Parry Bernstein FFD and Coquillart's extended FFD (numpy only).

Lattice points are flattened with the first axis fastest, `index = i + (l+1)*(j + (m+1)*k)`, the
order of Blender's Lattice objects. Deformations are written as displacements,
`X' = X + sum B_i(s) B_j(t) B_k(u) (P_ijk - P0_ijk)`, which equals the course's
`sum B B B P_ijk` inside the lattice (linear precision) and keeps float32 round-off small.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb
from typing import Callable

import numpy as np

from ..common.points import as_points

MAX_DEGREE = 8
FACE_TOLERANCE = 1e-6

FloatCurve = Callable[[np.ndarray], np.ndarray]


def _check_degrees(degrees: tuple[int, int, int]) -> tuple[int, int, int]:
    """Validate three lattice degrees (1..MAX_DEGREE) and return them as ints."""
    degrees = tuple(int(d) for d in degrees)
    if len(degrees) != 3:
        raise ValueError(f"need three degrees (l, m, n), got {len(degrees)}")
    for name, d in zip("lmn", degrees):
        if not 1 <= d <= MAX_DEGREE:
            raise ValueError(f"degree {name}={d} outside 1..{MAX_DEGREE} "
                             f"(resolution {d + 1} outside 2..{MAX_DEGREE + 1})")
    return degrees  # type: ignore[return-value]


def bernstein(degree: int, x: np.ndarray) -> np.ndarray:
    """Bernstein basis B_i^n(x) = C(n,i) (1-x)^(n-i) x^i for i = 0..n, stacked on a new last axis."""
    x = np.asarray(x, dtype=np.float64)
    up, down = [np.ones_like(x)], [np.ones_like(x)]
    for _ in range(degree):  # powers by repeated products: small loops over whole arrays
        up.append(up[-1] * x)
        down.append(down[-1] * (1.0 - x))
    return np.stack([comb(degree, i) * up[i] * down[degree - i] for i in range(degree + 1)], axis=-1)


def bernstein_derivative(degree: int, x: np.ndarray) -> np.ndarray:
    """d/dx of the Bernstein basis: n (B_{i-1}^{n-1} - B_i^{n-1}), stacked like `bernstein`."""
    low = bernstein(degree - 1, x)
    pad = np.zeros(low.shape[:-1] + (1,))
    return degree * (np.concatenate([pad, low], -1) - np.concatenate([low, pad], -1))


def lattice_shape(degrees: tuple[int, int, int]) -> tuple[int, int, int]:
    """Control points per axis (l+1, m+1, n+1)."""
    return tuple(d + 1 for d in _check_degrees(degrees))  # type: ignore[return-value]


def lattice_indices(degrees: tuple[int, int, int]) -> np.ndarray:
    """(P, 3) integer (i, j, k) of every flattened lattice point, first axis fastest."""
    nu, nv, nw = lattice_shape(degrees)
    k, j, i = np.meshgrid(np.arange(nw), np.arange(nv), np.arange(nu), indexing="ij")
    return np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)


@dataclass(frozen=True)
class Box:
    """A parallelepiped lattice box: corner `origin` and edge vectors `axes` rows S, T, U."""

    origin: np.ndarray
    axes: np.ndarray

    def __post_init__(self) -> None:
        origin = np.asarray(self.origin, dtype=np.float64).reshape(-1)
        axes = np.asarray(self.axes, dtype=np.float64)
        if origin.shape != (3,) or axes.shape != (3, 3):
            raise ValueError(f"box needs an origin of 3 and 3x3 axes, got {origin.shape}, {axes.shape}")
        if not (np.all(np.isfinite(origin)) and np.all(np.isfinite(axes))):
            raise ValueError("box origin or axes are not finite")
        lengths = np.linalg.norm(axes, axis=1)
        if np.any(lengths <= 1e-12 * max(1.0, lengths.max())):
            raise ValueError(f"degenerate box: edge lengths {lengths.tolist()} (zero size on an axis)")
        volume = abs(np.linalg.det(axes))
        if volume <= 1e-9 * np.prod(lengths):
            raise ValueError("degenerate box: the axes S, T, U are (nearly) coplanar")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "axes", axes)

    @property
    def size(self) -> float:
        """Length of the box diagonal, the scale that tolerances refer to."""
        return float(np.linalg.norm(self.axes.sum(axis=0)))


def box_from_bounds(lo: np.ndarray, hi: np.ndarray, padding: float = 0.0,
                    rotation: np.ndarray | None = None) -> Box:
    """Axis-aligned (or `rotation`-rotated, columns = box axes) box around lo..hi, grown by `padding` per side."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    lo, hi = lo - padding, hi + padding
    return Box(origin=rot @ lo, axes=(rot * (hi - lo)).T)


def fit_box(points: np.ndarray, padding: float = 0.0) -> Box:
    """Axis-aligned box around points, each side grown by `padding` times their largest dimension.

    A flat axis (a plane's thickness) is grown by 5 % of the largest dimension so the box has volume.
    """
    pts = as_points(points)
    if padding < 0:
        raise ValueError(f"padding must be >= 0, got {padding}")
    if len(pts) == 0:
        raise ValueError("no points to fit a lattice to")
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    largest = float((hi - lo).max())
    if largest <= 0:
        raise ValueError("all points coincide: cannot fit a lattice box")
    pad = np.full(3, padding * largest)
    flat = (hi - lo) + 2 * pad <= 1e-9 * largest
    pad[flat] = 0.05 * largest
    return box_from_bounds(lo - pad, hi + pad)


def lattice_points(box: Box, degrees: tuple[int, int, int]) -> np.ndarray:
    """(P, 3) rest control points P0_ijk = X0 + i/l S + j/m T + k/n U of an undeformed lattice."""
    degrees = _check_degrees(degrees)
    frac = lattice_indices(degrees) / np.array(degrees, dtype=np.float64)
    return box.origin + frac @ box.axes


def local_coordinates(points: np.ndarray, box: Box) -> np.ndarray:
    """(s, t, u) of points by the course's projection s = (TxU).(X-X0) / ((TxU).S), and cyclically."""
    pts = as_points(points)
    s_ax, t_ax, u_ax = box.axes
    normals = np.stack([np.cross(t_ax, u_ax), np.cross(s_ax, u_ax), np.cross(s_ax, t_ax)])
    denom = np.einsum("ij,ij->i", normals, box.axes)
    return (pts - box.origin) @ normals.T / denom


def inside_mask(stu: np.ndarray, tol: float = FACE_TOLERANCE) -> np.ndarray:
    """True where all local coordinates lie in [-tol, 1 + tol] (points on faces count as inside)."""
    return np.all((stu >= -tol) & (stu <= 1.0 + tol), axis=-1)


def bezier_volume(stu: np.ndarray, control: np.ndarray) -> np.ndarray:
    """Trivariate Bernstein sum of control (l+1, m+1, n+1, D) at (N, 3) parameters, contracted per axis."""
    l, m, n = (d - 1 for d in control.shape[:3])
    bs, bt, bu = bernstein(l, stu[:, 0]), bernstein(m, stu[:, 1]), bernstein(n, stu[:, 2])
    return _contract(bs, bt, bu, control)


def _contract(bs: np.ndarray, bt: np.ndarray, bu: np.ndarray, control: np.ndarray) -> np.ndarray:
    """sum_ijk bs_i bt_j bu_k control_ijk per point, one axis at a time (loops over the small lattice axes)."""
    out = np.zeros((len(bs), control.shape[-1]))
    for i in range(control.shape[0]):
        row = np.zeros_like(out)
        for j in range(control.shape[1]):
            row += bt[:, j, None] * (bu @ control[i, j])
        out += bs[:, i, None] * row
    return out


def _grid(control: np.ndarray, degrees: tuple[int, int, int]) -> np.ndarray:
    """Flattened (P, 3) points (first axis fastest) as a (l+1, m+1, n+1, 3) grid."""
    nu, nv, nw = (d + 1 for d in degrees)
    ctrl = as_points(control, "control points")
    if len(ctrl) != nu * nv * nw:
        raise ValueError(f"a {nu}x{nv}x{nw} lattice needs {nu * nv * nw} control points, got {len(ctrl)}")
    return ctrl.reshape(nw, nv, nu, 3).transpose(2, 1, 0, 3)


def _factor_weights(factor: float | np.ndarray, w: np.ndarray, w_curve: FloatCurve | None) -> np.ndarray:
    """Per-point factor: `factor` (scalar or per point) times the optional curve over w."""
    weight = np.broadcast_to(np.asarray(factor, dtype=np.float64), w.shape).copy()
    if w_curve is not None:
        weight *= np.asarray(w_curve(w), dtype=np.float64)
    return weight


def ffd(points: np.ndarray, box: Box, control: np.ndarray, degrees: tuple[int, int, int], *,
        extend: bool = False, tol: float = FACE_TOLERANCE, factor: float | np.ndarray = 1.0,
        w_curve: FloatCurve | None = None) -> np.ndarray:
    """Sederberg-Parry FFD of points by the deformed lattice `control` (flattened, first axis fastest).

    Outside points stay unchanged unless `extend`, which moves them with the nearest face point
    (coordinates clamped to the box). `factor` scales the displacement, `w_curve(w)` weights it by w.
    """
    degrees = _check_degrees(degrees)
    pts = as_points(points)
    delta = _grid(control, degrees) - _grid(lattice_points(box, degrees), degrees)
    stu = local_coordinates(pts, box)
    clamped = np.clip(stu, 0.0, 1.0)
    weight = _factor_weights(factor, clamped[:, 2], w_curve)
    if not extend:
        weight = np.where(inside_mask(stu, tol), weight, 0.0)
    return pts + weight[:, None] * bezier_volume(clamped, delta)


def elevate(control: np.ndarray, degrees: tuple[int, int, int], axis: int) -> tuple[np.ndarray, tuple[int, int, int]]:
    """Raise the lattice degree on one axis by one without changing the deformation (Bezier degree elevation)."""
    degrees = _check_degrees(degrees)
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2, got {axis}")
    grid = np.moveaxis(_grid(control, degrees), axis, 0)
    n = degrees[axis]
    new = np.empty((n + 2,) + grid.shape[1:])
    new[0], new[-1] = grid[0], grid[-1]
    for i in range(1, n + 1):
        a = i / (n + 1)
        new[i] = a * grid[i - 1] + (1 - a) * grid[i]
    new_degrees = list(degrees)
    new_degrees[axis] = n + 1
    new_degrees = _check_degrees(tuple(new_degrees))
    flat = np.moveaxis(new, 0, axis).transpose(2, 1, 0, 3).reshape(-1, 3)
    return flat, new_degrees


# --- Extended FFD (Coquillart): lattices made of Bezier cells, local coordinates by Newton inversion ---

@dataclass(frozen=True)
class CellLattice:
    """An EFFD lattice: rest control `points` (P, 3) and `cells` (C, l+1, m+1, n+1) indices into them."""

    kind: str
    points: np.ndarray
    cells: np.ndarray
    degrees: tuple[int, int, int]
    sectors: int = 0

    @property
    def size(self) -> float:
        """Diagonal of the rest points' bounding box."""
        return float(np.linalg.norm(np.ptp(self.points, axis=0)))


def cylinder_lattice(center: np.ndarray, radius: float, height: float, *, sectors: int = 4,
                     radial_degree: int = 1, height_degree: int = 3) -> CellLattice:
    """Coquillart's cylindrical lattice about +z: `sectors` cubic wedge cells sharing the axis points.

    Cage order: the n+1 axis points first (bottom to top), then ring a = 1..l, angle j, height k
    at `n+1 + (a-1) + l*(j + 3*sectors*k)`. Each wedge spans s = radius fraction, t = angle, u = height.
    """
    if radius <= 0 or height <= 0:
        raise ValueError(f"cylinder needs radius > 0 and height > 0, got {radius}, {height}")
    if sectors < 3:
        raise ValueError(f"cylinder needs at least 3 sectors, got {sectors}")
    l, m, n = _check_degrees((radial_degree, 3, height_degree))
    center = np.asarray(center, dtype=np.float64).reshape(3)
    ring_count = 3 * sectors
    dphi = 2 * np.pi / sectors
    kappa = 4.0 / 3.0 * np.tan(dphi / 4.0)
    phi_ends = np.arange(sectors) * dphi
    # per sector: end points on the unit circle, inner control points along the end tangents
    ring = np.empty((ring_count, 2))
    for c, phi in enumerate(phi_ends):
        p0 = np.array([np.cos(phi), np.sin(phi)])
        p3 = np.array([np.cos(phi + dphi), np.sin(phi + dphi)])
        ring[3 * c] = p0
        ring[3 * c + 1] = p0 + kappa * np.array([-p0[1], p0[0]])
        ring[3 * c + 2] = p3 - kappa * np.array([-p3[1], p3[0]])
    z = center[2] + height * np.arange(n + 1) / n
    axis_pts = np.column_stack([np.full(n + 1, center[0]), np.full(n + 1, center[1]), z])
    a = np.arange(1, l + 1) / l
    pts = np.empty((n + 1, ring_count, l, 3))
    pts[..., 0] = center[0] + radius * ring[None, :, None, 0] * a[None, None, :]
    pts[..., 1] = center[1] + radius * ring[None, :, None, 1] * a[None, None, :]
    pts[..., 2] = z[:, None, None]
    points = np.concatenate([axis_pts, pts.reshape(-1, 3)])
    cells = np.empty((sectors, l + 1, m + 1, n + 1), dtype=np.int64)
    for c in range(sectors):
        for b in range(m + 1):
            j = (3 * c + b) % ring_count
            for k in range(n + 1):
                cells[c, 0, b, k] = k
                for ai in range(1, l + 1):
                    cells[c, ai, b, k] = n + 1 + (ai - 1) + l * (j + ring_count * k)
    return CellLattice("CYLINDER", points, cells, (l, m, n), sectors)


def joined_lattice(box: Box, second_length: float, degrees: tuple[int, int, int]) -> CellLattice:
    """Two box lattices joined along S: `box`, then a box of S-length `second_length` sharing its s=1 face.

    Cage order: one (2l+1) x (m+1) x (n+1) grid, first axis fastest; cell c uses columns c*l .. c*l+l.
    """
    l, m, n = _check_degrees(degrees)
    if second_length <= 0:
        raise ValueError(f"second box length must be > 0, got {second_length}")
    s_ax = box.axes[0]
    second = Box(box.origin + s_ax, np.stack([s_ax / np.linalg.norm(s_ax) * second_length, *box.axes[1:]]))
    cols = [box.origin + s_ax * (i / l) for i in range(l + 1)]
    cols += [second.origin + second.axes[0] * (i / l) for i in range(1, l + 1)]
    cols = np.array(cols)
    j, k = np.arange(m + 1) / m, np.arange(n + 1) / n
    grid = (cols[:, None, None, :] + j[None, :, None, None] * box.axes[1]
            + k[None, None, :, None] * box.axes[2])
    points = grid.transpose(2, 1, 0, 3).reshape(-1, 3)
    width = 2 * l + 1
    cells = np.empty((2, l + 1, m + 1, n + 1), dtype=np.int64)
    for c in range(2):
        a, b, kk = np.meshgrid(np.arange(l + 1), np.arange(m + 1), np.arange(n + 1), indexing="ij")
        cells[c] = (c * l + a) + width * (b + (m + 1) * kk)
    return CellLattice("JOINED", points, cells, (l, m, n))


def join_c1(lattice: CellLattice, control: np.ndarray) -> np.ndarray:
    """Move the shared face of a JOINED lattice so the deformation is C1 across the join (returns a copy)."""
    if lattice.kind != "JOINED":
        raise ValueError(f"join_c1 needs a JOINED lattice, got {lattice.kind}")
    ctrl = as_points(control, "control points").copy()
    if ctrl.shape != lattice.points.shape:
        raise ValueError(f"need {len(lattice.points)} control points, got {len(ctrl)}")
    l = lattice.degrees[0]
    face, left, right = lattice.cells[0, l], lattice.cells[0, l - 1], lattice.cells[1, 1]
    rest = lattice.points
    h_a = np.linalg.norm(rest[face] - rest[left], axis=-1)
    h_b = np.linalg.norm(rest[right] - rest[face], axis=-1)
    ctrl[face] = ((h_b[..., None] * ctrl[left] + h_a[..., None] * ctrl[right])
                  / (h_a + h_b)[..., None])
    return ctrl


def _cell_eval(stu: np.ndarray, control: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bezier volume values (N, 3) and Jacobians (N, 3, 3) (columns d/ds, d/dt, d/du) at stu.

    Value and the three derivatives share the contractions over u: 2 (l+1)(m+1) small matrix
    products per call instead of 4.
    """
    l, m, n = (d - 1 for d in control.shape[:3])
    bs, bt, bu = bernstein(l, stu[:, 0]), bernstein(m, stu[:, 1]), bernstein(n, stu[:, 2])
    ds, dt, du = (bernstein_derivative(l, stu[:, 0]), bernstein_derivative(m, stu[:, 1]),
                  bernstein_derivative(n, stu[:, 2]))
    value, d_s, d_t, d_u = (np.zeros((len(stu), control.shape[-1])) for _ in range(4))
    for i in range(l + 1):
        row, row_t, row_u = (np.zeros_like(value) for _ in range(3))
        for j in range(m + 1):
            along, along_u = bu @ control[i, j], du @ control[i, j]
            row += bt[:, j, None] * along
            row_t += dt[:, j, None] * along
            row_u += bt[:, j, None] * along_u
        value += bs[:, i, None] * row
        d_s += ds[:, i, None] * row
        d_t += bs[:, i, None] * row_t
        d_u += bs[:, i, None] * row_u
    return value, np.stack([d_s, d_t, d_u], axis=-1)


def check_cells(lattice: CellLattice) -> None:
    """Raise ValueError if a rest cell folds, collapses inside, or is mirrored against the others."""
    q = np.linspace(0.1, 0.9, 5)
    samples = np.stack(np.meshgrid(q, q, q, indexing="ij"), -1).reshape(-1, 3)
    orientation = 0.0
    for c, cell in enumerate(lattice.cells):
        _, jac = _cell_eval(samples, lattice.points[cell])
        det = np.linalg.det(jac)
        scale = np.prod(np.linalg.norm(jac, axis=1), axis=-1)
        orientation = orientation or float(np.sign(det[0]))
        if np.any(det * orientation <= 1e-9 * scale):
            raise ValueError(f"EFFD cell {c} is not invertible (its Jacobian changes sign or vanishes)")


@dataclass(frozen=True)
class EffdCoordinates:
    """Per point: cell index (-1 outside), local (s, t, u), and whether Newton converged."""

    cell: np.ndarray
    stu: np.ndarray
    converged: np.ndarray

    @property
    def failed(self) -> np.ndarray:
        """Indices of points whose inversion did not converge in any cell."""
        return np.flatnonzero(~self.converged)


def effd_coordinates(points: np.ndarray, lattice: CellLattice, *, tol: float = 1e-7,
                     max_iter: int = 40, face_tol: float = FACE_TOLERANCE) -> EffdCoordinates:
    """Invert every cell's rest Bezier volume by damped Newton; keep the cell that contains the point.

    Only cells whose control-point bounding box holds the point are tried. A point is `converged`
    when one of them reproduces it within `tol` of the lattice size, or none can hold it; points
    outside every cell get cell -1 and are left alone.
    """
    pts = as_points(points)
    check_cells(lattice)
    size = lattice.size
    n_pts = len(pts)
    cell_of = np.full(n_pts, -1, dtype=np.int64)
    stu_of = np.zeros((n_pts, 3))
    candidate = np.zeros(n_pts, dtype=bool)
    located = np.zeros(n_pts, dtype=bool)
    best_out = np.full(n_pts, np.inf)
    for c, cell in enumerate(lattice.cells):
        ctrl = lattice.points[cell]
        flat = ctrl.reshape(-1, 3)
        margin = face_tol * size
        # convex hull property: a cell lies inside the bounding box of its control points
        near = np.flatnonzero(np.all((pts >= flat.min(0) - margin) & (pts <= flat.max(0) + margin), axis=1)
                              & (cell_of < 0))  # a point inside an earlier cell needs no other
        if len(near) == 0:
            continue
        candidate[near] = True
        stu, ok = _newton(pts[near], ctrl, tol * size, max_iter)
        located[near] |= ok
        outside = np.max(np.maximum(-stu, stu - 1.0), axis=1)
        better = ok & (outside <= face_tol) & (outside < best_out[near])
        sel = near[better]
        cell_of[sel], stu_of[sel], best_out[sel] = c, stu[better], outside[better]
    stu_of = np.clip(stu_of, 0.0, 1.0)
    return EffdCoordinates(cell_of, stu_of, located | ~candidate)


def _newton(pts: np.ndarray, ctrl: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, np.ndarray]:
    """Damped Newton (Levenberg-Marquardt) for F(stu) = X in one cell, started at the cell centre.

    A point counts as converged once its residual is within `tol`; it then gets one more step
    (quadratic convergence takes it far below `tol`); the best iterate is returned, so a step
    at a singular point (a cylinder's axis) cannot spoil it. A point still beyond [-0.5, 1.5]
    after six steps is settled as outside this cell (it counts as converged, its stu says outside).
    """
    stu = np.full((len(pts), 3), 0.5)
    best, best_res = stu.copy(), np.full(len(pts), np.inf)
    ok = np.zeros(len(pts), dtype=bool)
    polish = np.full(len(pts), 2)
    scale = float(np.linalg.norm(np.ptp(ctrl.reshape(-1, 3), axis=0)))
    lam = 1e-12 * scale * scale
    for it in range(max_iter + 2):
        if it == 6:  # still far outside the cell after six steps: it is not in this cell
            gone = ~ok & np.any((stu < -0.5) | (stu > 1.5), axis=1)
            polish[gone], ok[gone], best[gone] = 0, True, stu[gone]
        idx = np.flatnonzero(polish > 0)
        if len(idx) == 0:
            break
        value, jac = _cell_eval(stu[idx], ctrl)
        resid = value - pts[idx]
        norm = np.linalg.norm(resid, axis=1)
        improved = norm < best_res[idx]
        best[idx[improved]], best_res[idx[improved]] = stu[idx[improved]], norm[improved]
        ok[idx[norm <= tol]] = True
        polish[idx[ok[idx]]] -= 1
        jac_t = jac.transpose(0, 2, 1)
        step = np.linalg.solve(jac_t @ jac + lam * np.eye(3), jac_t @ resid[..., None])[..., 0]
        stu[idx] = np.clip(stu[idx] - step, -2.0, 3.0)
    return best, ok


def effd(points: np.ndarray, lattice: CellLattice, control: np.ndarray, *,
         coords: EffdCoordinates | None = None, factor: float | np.ndarray = 1.0,
         w_curve: FloatCurve | None = None) -> np.ndarray:
    """Extended FFD: move points inside the lattice by the cells' displacement sums; others stay put."""
    pts = as_points(points)
    ctrl = as_points(control, "control points")
    if ctrl.shape != lattice.points.shape:
        raise ValueError(f"the {lattice.kind} lattice needs {len(lattice.points)} control points, got {len(ctrl)}")
    coords = effd_coordinates(pts, lattice) if coords is None else coords
    delta = ctrl - lattice.points
    out = pts.copy()
    weight = _factor_weights(factor, coords.stu[:, 2], w_curve)
    for c, cell in enumerate(lattice.cells):
        sel = np.flatnonzero(coords.cell == c)
        if len(sel):
            out[sel] += weight[sel, None] * bezier_volume(coords.stu[sel], delta[cell])
    return out

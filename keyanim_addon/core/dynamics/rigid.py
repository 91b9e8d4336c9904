"""Rigid bodies that rotate: mass properties of meshes, torques of off-centre forces, and Euler's equations.

Mass properties assume uniform density. Closed forms for a box, a sphere and a cylinder; any closed triangle mesh
by signed tetrahedra (each triangle with the origin). The mesh must be closed and consistently oriented (every
edge used once in each direction): for an open mesh the signed sum depends on where the origin is, so the result
would be meaningless and `mesh_mass_properties` refuses it. Inward-facing meshes (negative volume) are flipped.
Self-intersections are not detected: overlapping parts count as often as they wind.

Motion: each body carries its principal moments I (body frame = principal axes), an orientation quaternion
q (w, x, y, z), body → world, and its body-frame angular momentum M. The torque-free rotation is integrated by
the splitting of the free rigid body into three exactly solvable rotations about the body axes
(H = Σ Mᵢ²/2Iᵢ, each term's flow is a rotation about axis i by h·Mᵢ/Iᵢ), composed symmetrically (2nd order) or by
Yoshida's triple jump (4th order, the default). The splitting is symplectic: the world angular momentum R·M is
kept to round-off and the energy error stays bounded (O((|ω|h)⁴) relative at 4th order, no drift). Forces and
torques enter as half kicks on either side (kick-drift-kick leapfrog), the translation is velocity Verlet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from ..rotation.quaternion import quat_to_matrix

Wrench = Callable[[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
ORDERS = (2, 4)


@dataclass(frozen=True)
class MassProperties:
    """Mass, volume, centre of mass and inertia tensor about the centre of mass (in the mesh's axes)."""
    mass: float
    volume: float
    centre: np.ndarray
    inertia: np.ndarray


def _positive(value: float, name: str) -> float:
    """A finite positive float; ValueError naming `name` otherwise."""
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and positive, got {value!r}")
    return value


def box_inertia(mass: float, size: tuple[float, float, float]) -> np.ndarray:
    """Inertia of a solid box of edge lengths (a, b, c) about its centre: m/12·(b²+c², a²+c², a²+b²)."""
    m = _positive(mass, "mass")
    a, b, c = (_positive(s, "box size") for s in size)
    return np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * (m / 12.0)


def sphere_inertia(mass: float, radius: float) -> np.ndarray:
    """Inertia of a solid ball about its centre: 2/5·m·r² on every axis."""
    return np.eye(3) * (0.4 * _positive(mass, "mass") * _positive(radius, "radius") ** 2)


def cylinder_inertia(mass: float, radius: float, height: float, axis: int = 2) -> np.ndarray:
    """Inertia of a solid cylinder about its centre: m·r²/2 along its axis, m(3r²+h²)/12 across it."""
    m, r, h = _positive(mass, "mass"), _positive(radius, "radius"), _positive(height, "height")
    if axis not in (0, 1, 2):
        raise ValueError(f"cylinder axis must be 0, 1 or 2, got {axis!r}")
    d = np.full(3, m * (3 * r * r + h * h) / 12.0)
    d[axis] = 0.5 * m * r * r
    return np.diag(d)


def check_closed(triangles: np.ndarray, vertex_count: int) -> None:
    """Raise ValueError unless every edge is used exactly once in each direction (closed, oriented, manifold)."""
    tri = np.asarray(triangles, dtype=np.int64)
    if tri.ndim != 2 or tri.shape[1] != 3 or len(tri) < 4:
        raise ValueError(f"the mesh is open or too small: a closed mesh needs at least 4 triangles as (T, 3) "
                         f"indices, got shape {tri.shape}")
    if tri.min() < 0 or tri.max() >= vertex_count:
        raise ValueError("triangle indices out of range of the vertices")
    i, j = tri.ravel(), tri[:, [1, 2, 0]].ravel()
    if (i == j).any():
        raise ValueError("degenerate triangle: a repeated vertex index")
    n = np.int64(vertex_count)
    directed = i * n + j
    uniq, counts = np.unique(directed, return_counts=True)
    if (counts > 1).any():
        raise ValueError(f"{int((counts > 1).sum())} edges are used twice in the same direction: the mesh is "
                         "non-manifold or its faces are not consistently oriented")
    missing = ~np.isin(j * n + i, uniq)
    if missing.any():
        raise ValueError(f"the mesh is open ({int(missing.sum())} boundary edges): its volume and inertia are "
                         "undefined (close the holes first)")


def mesh_mass_properties(vertices: np.ndarray, triangles: np.ndarray, density: float = 1.0) -> MassProperties:
    """Mass properties of the solid bounded by a closed triangle mesh, by signed tetrahedra from the origin.

    Each triangle (a, b, c) spans a tetrahedron with the origin of signed volume det[a b c]/6 and second moment
    det·A·C·Aᵀ with A = [a b c] and C the canonical covariance of the unit tetrahedron; the signed sums are the
    solid's volume, first and second moments, independent of the origin for a closed mesh.
    """
    rho = _positive(density, "density")
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or not np.isfinite(v).all():
        raise ValueError(f"vertices must be finite (V, 3) coordinates, got shape {v.shape}")
    check_closed(triangles, len(v))
    tri = np.asarray(triangles, dtype=np.int64)
    shift = v.mean(axis=0)
    a = np.transpose(v[tri] - shift, (0, 2, 1))
    det = np.linalg.det(a)
    volume = det.sum() / 6.0
    scale = np.abs(v - shift).max()
    if abs(volume) <= 1e-12 * scale ** 3:
        raise ValueError("the mesh encloses no volume (flat or self-cancelling)")
    canonical = (np.ones((3, 3)) + np.eye(3)) / 120.0
    cov = np.einsum("t,tij,jk,tlk->il", det, a, canonical, a)
    first = (det[:, None] * a.sum(axis=2)).sum(axis=0) / 24.0
    if volume < 0:
        volume, cov, first = -volume, -cov, -first
    mass = rho * volume
    centre = first / volume
    cov_c = rho * cov - mass * np.outer(centre, centre)
    inertia = np.trace(cov_c) * np.eye(3) - cov_c
    return MassProperties(mass, volume, centre + shift, 0.5 * (inertia + inertia.T))


def principal_axes(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (ascending) and a proper rotation whose columns are the principal axes."""
    inertia = np.asarray(inertia, dtype=np.float64)
    if inertia.shape != (3, 3) or not np.isfinite(inertia).all() or not np.allclose(inertia, inertia.T,
                                                                                       atol=1e-12 * np.abs(inertia).max()):
        raise ValueError("inertia must be a finite symmetric 3×3 matrix")
    moments, axes = np.linalg.eigh(inertia)
    if moments[0] <= 0 or moments[2] > (moments[0] + moments[1]) * (1 + 1e-9):
        raise ValueError(f"not the inertia of a body: principal moments {moments} break the triangle inequality")
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0
    return moments, axes


def wrench(points: np.ndarray, forces: np.ndarray, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total force and torque about each body's centre of forces applied at world points.

    points, forces: (B, K, 3) (K forces per body) or (B, 3); centres: (B, 3). Torque τ = Σ (p − c) × f.
    """
    p = np.asarray(points, dtype=np.float64)
    f = np.asarray(forces, dtype=np.float64)
    c = np.asarray(centres, dtype=np.float64)
    if p.ndim == 2:
        p, f = p[:, None], f[:, None]
    if p.shape != f.shape or p.ndim != 3 or p.shape[2] != 3 or c.shape != (p.shape[0], 3):
        raise ValueError(f"points and forces must be (B, K, 3) and centres (B, 3), got {p.shape}, {f.shape}, {c.shape}")
    return f.sum(axis=1), np.cross(p - c[:, None], f).sum(axis=1)


def body_to_world(quats: np.ndarray, centres: np.ndarray, local: np.ndarray) -> np.ndarray:
    """World positions of body-fixed points `local` (B, K, 3), principal frame, for poses (B, 4), (B, 3)."""
    return centres[:, None] + np.einsum("bij,bkj->bki", quat_to_matrix(quats), np.asarray(local, dtype=np.float64))


def _axis_rotation(q: np.ndarray, m: np.ndarray, inv_moments: np.ndarray, axis: int, h: float) -> None:
    """Exact flow of Mₖ²/2Iₖ over h, in place: the body turns by θ = h·Mₖ/Iₖ about body axis k, M by −θ.

    Component-major arrays q (4, B), m (3, B); q ← q·(cos θ/2, sin θ/2·eₖ) written out per component.
    """
    half = (0.5 * h) * m[axis] * inv_moments[axis]
    ch, sh = np.cos(half), np.sin(half)
    c, s = ch * ch - sh * sh, 2.0 * ch * sh
    j, k = (axis + 1) % 3, (axis + 2) % 3
    m[j], m[k] = c * m[j] + s * m[k], c * m[k] - s * m[j]
    a, j, k = axis + 1, j + 1, k + 1
    q[0], q[a], q[j], q[k] = q[0] * ch - q[a] * sh, q[0] * sh + q[a] * ch, q[j] * ch + q[k] * sh, q[k] * ch - q[j] * sh


def _matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions (B, 4) without the checks of `quat_to_matrix` (hot loop)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


_YOSHIDA_1 = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
_YOSHIDA_0 = 1.0 - 2.0 * _YOSHIDA_1


def _sequence(order: int) -> tuple[tuple[int, float], ...]:
    """(axis, fraction of h) of the composition: Strang 1(½) 2(½) 3(1) 2(½) 1(½), or Yoshida's triple jump of it
    with the adjacent rotations about axis 1 merged."""
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS}, got {order!r}")
    seq: list[tuple[int, float]] = []
    for w in ((1.0,) if order == 2 else (_YOSHIDA_1, _YOSHIDA_0, _YOSHIDA_1)):
        for axis, f in ((0, 0.5), (1, 0.5), (2, 1.0), (1, 0.5), (0, 0.5)):
            if seq and seq[-1][0] == axis:
                seq[-1] = (axis, seq[-1][1] + f * w)
            else:
                seq.append((axis, f * w))
    return tuple(seq)


def free_rotation(quats: np.ndarray, momenta: np.ndarray, moments: np.ndarray, h: float,
                  order: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """One torque-free step of length h: new orientations (B, 4) and body angular momenta (B, 3)."""
    q = np.array(np.asarray(quats, dtype=np.float64).T)
    m = np.array(np.asarray(momenta, dtype=np.float64).T)
    inv = 1.0 / np.asarray(moments, dtype=np.float64).T
    for axis, f in _sequence(order):
        _axis_rotation(q, m, inv, axis, f * h)
    q /= np.sqrt((q * q).sum(axis=0))
    return q.T, m.T


@dataclass
class Trajectory:
    """Sampled motion of B bodies at steps+1 times: centres, velocities, orientations, world ω and L."""
    times: np.ndarray
    centres: np.ndarray
    velocities: np.ndarray
    quats: np.ndarray
    omega: np.ndarray
    momentum: np.ndarray


def _state(b: int, centres, velocities, quats, omega) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The B bodies' start state as float64 arrays: centres, velocities (B, 3), quaternions (B, 4), world angular
    velocities (B, 3); ValueError naming the first that is not finite."""
    x = np.array(centres, dtype=np.float64).reshape(b, 3)
    v = np.array(velocities, dtype=np.float64).reshape(b, 3)
    q = np.array(quats, dtype=np.float64).reshape(b, 4)
    w = np.array(omega, dtype=np.float64).reshape(b, 3)
    for name, arr in (("centres", x), ("velocities", v), ("quats", q), ("omega", w)):
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} must be finite")
    return x, v, q, w


def _bodies(mass: np.ndarray, moments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Checked per-body masses (B,) and principal moments (B, 3)."""
    mass = np.atleast_1d(np.asarray(mass, dtype=np.float64))
    moments = np.atleast_2d(np.asarray(moments, dtype=np.float64))
    if moments.shape != (len(mass), 3):
        raise ValueError(f"moments must be (B, 3) for B = {len(mass)} masses, got {moments.shape}")
    if not (np.isfinite(mass).all() and (mass > 0).all()):
        raise ValueError("every mass must be finite and positive")
    if not (np.isfinite(moments).all() and (moments > 0).all()):
        raise ValueError("every principal moment must be finite and positive")
    return mass, moments


def max_steps(bodies: int, budget_bytes: float = 512e6) -> int:
    """Largest step count whose stored trajectory ((4+3·5)·8 bytes per body and sample) fits the budget."""
    return int(budget_bytes // (19 * 8 * max(bodies, 1))) - 1


def check_run(bodies: int, gravity: Sequence[float], h: float, steps: int) -> tuple[np.ndarray, int]:
    """The gravity (3,) and step count of a run of `bodies` bodies, or ValueError naming what is not finite,
    positive or within the trajectory's memory budget (`max_steps`)."""
    g = np.asarray(gravity, dtype=np.float64).reshape(3)
    if not np.isfinite(g).all():
        raise ValueError("gravity must be finite")
    if not (math.isfinite(h) and h > 0) or int(steps) != steps or steps < 1:
        raise ValueError(f"time step must be positive and steps a positive integer, got {h!r}, {steps!r}")
    steps = int(steps)
    if steps > max_steps(bodies):
        raise ValueError(f"{steps} steps × {bodies} bodies need {(steps + 1) * bodies * 152 / 1e6:.0f} MB, over the "
                         f"512 MB budget (at most {max_steps(bodies)} steps)")
    return g, steps


def simulate(mass: np.ndarray, moments: np.ndarray, centres: np.ndarray, velocities: np.ndarray,
             quats: np.ndarray, omega: np.ndarray, h: float, steps: int, wrench_fn: Optional[Wrench] = None,
             order: int = 4, t0: float = 0.0) -> Trajectory:
    """Integrate B rigid bodies for `steps` steps of h: kick-drift-kick with the exact-axis free rotation.

    omega: initial world angular velocities (B, 3); quats map the principal frame to world.
    wrench_fn(t, centres, velocities, quats, omega_world) -> (forces (B, 3), torques about the centres (B, 3)).
    """
    mass, moments = _bodies(mass, moments)
    b = len(mass)
    x, v, q, w = _state(b, centres, velocities, quats, omega)
    h = _positive(h, "time step")
    if int(steps) != steps or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    steps = int(steps)
    if steps > max_steps(b):
        raise ValueError(f"{steps} steps × {b} bodies need {(steps + 1) * b * 152 / 1e6:.0f} MB, over the "
                         f"512 MB budget (at most {max_steps(b)} steps)")
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    if (norm < 1e-12).any():
        raise ValueError("zero quaternion: it describes no rotation")
    q /= norm
    m = np.einsum("bji,bj->bi", quat_to_matrix(q), w) * moments

    out = Trajectory(t0 + h * np.arange(steps + 1), np.empty((steps + 1, b, 3)), np.empty((steps + 1, b, 3)),
                     np.empty((steps + 1, b, 4)), np.empty((steps + 1, b, 3)), np.empty((steps + 1, b, 3)))

    def world(qq: np.ndarray, mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = _matrix(qq)
        return np.einsum("bij,bj->bi", r, mm / moments), np.einsum("bij,bj->bi", r, mm)

    def kick(t: float, dt: float) -> None:
        if wrench_fn is None:
            return
        om, _ = world(q, m)
        f, tau = wrench_fn(t, x, v, q, om)
        v[:] += np.asarray(f, dtype=np.float64) * (dt / mass[:, None])
        m[:] += np.einsum("bji,bj->bi", _matrix(q), np.asarray(tau, dtype=np.float64)) * dt

    def record(i: int) -> None:
        out.centres[i], out.velocities[i], out.quats[i] = x, v, q
        out.omega[i], out.momentum[i] = world(q, m)

    record(0)
    for i in range(steps):
        t = t0 + i * h
        kick(t, 0.5 * h)
        x[:] += v * h
        q[:], m[:] = free_rotation(q, m, moments, h, order)
        kick(t + h, 0.5 * h)
        record(i + 1)
    return out


def kinetic_energy(mass: np.ndarray, moments: np.ndarray, velocities: np.ndarray, quats: np.ndarray,
                   omega: np.ndarray) -> np.ndarray:
    """Translational plus rotational kinetic energy ½m|v|² + ½ωᵀIω of each body (any leading axes)."""
    wb = np.einsum("...ji,...j->...i", quat_to_matrix(quats), omega)
    return 0.5 * (mass * np.einsum("...i,...i->...", velocities, velocities)
                  + np.einsum("...i,...i->...", moments * wb, wb))

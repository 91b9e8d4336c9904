"""Free rigid bodies meeting colliders edge on edge and on a collider's vertex (core.dynamics.edge_contact through
rigid_contact.simulate's `faces`): a box across a sharp ridge, a box onto an upward spike, a box sliding edge first
into a bar's edge; and the same runs without `faces` (vertices only) failing the same assertions."""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from keyanim_addon.core.dynamics import rigid  # noqa: E402
from keyanim_addon.core.dynamics import rigid_contact as rc  # noqa: E402
from keyanim_addon.core.rotation.quaternion import matrix_to_quat, quat_to_matrix  # noqa: E402

G = 9.81
BOX = (0.4, 0.3, 0.2)
HULL = np.array([[sx * BOX[0] / 2, sy * BOX[1] / 2, sz * BOX[2] / 2]
                 for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
# outward triangles of the box, vertex index = 4·ix + 2·iy + iz
FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                  [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
MASS = 2.0
MOMENTS = np.diag(rigid.box_inertia(MASS, BOX))
TOL = 1e-4 * float(np.linalg.norm(HULL, axis=1).max())  # rigid_contact's contact tolerance for this box


def convex_triangles(v: np.ndarray, t: list) -> np.ndarray:
    """The triangles (T, 3, 3) of index triples into vertices v."""
    return v[np.array(t)]


def prism(w: float = 0.3, height: float = 0.3, length: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A triangular prism on z = 0 along y with its ridge (top edge) at x = 0, z = height: vertices, triangles."""
    v = np.array([[-w, -length, 0], [w, -length, 0], [0, -length, height], [-w, length, 0], [w, length, 0],
                  [0, length, height]], float)
    return v, convex_triangles(v, [[0, 1, 2], [3, 5, 4], [0, 2, 5], [0, 5, 3], [1, 4, 5], [1, 5, 2], [0, 3, 4],
                                   [0, 4, 1]])


def spike(r: float = 0.05, height: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A thin four-sided pyramid standing on z = 0, its tip at (0.013, 0.007, height) (off the box's diagonals)."""
    v = np.array([[-r, -r, 0], [r, -r, 0], [r, r, 0], [-r, r, 0], [0.013, 0.007, height]], float)
    return v, convex_triangles(v, [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4], [0, 2, 1], [0, 3, 2]])


def box_vertices(run: rc.ContactRun) -> np.ndarray:
    """World vertices of the box at every step (S, 8, 3)."""
    tr = run.trajectory
    return tr.centres[:, 0, None] + np.einsum("sij,kj->ski", quat_to_matrix(tr.quats[:, 0]), HULL)


def sat_depth(a: np.ndarray, b: np.ndarray, axes: np.ndarray) -> float:
    """Penetration depth of two convex polyhedra by the separating-axis theorem (0 when apart): the least overlap
    of their projections over the face normals and edge cross products in `axes`."""
    axes = axes[np.linalg.norm(axes, axis=1) > 1e-9]
    axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    pa, pb = a @ axes.T, b @ axes.T
    overlap = np.minimum(pa.max(axis=0) - pb.min(axis=0), pb.max(axis=0) - pa.min(axis=0))
    return max(0.0, float(overlap.min()))


def depth_in(verts: np.ndarray, poly_v: np.ndarray, poly_t: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """SAT depth of the box (per step) in a convex collider, an independent reference of the contacts."""
    pn = np.cross(poly_t[:, 1] - poly_t[:, 0], poly_t[:, 2] - poly_t[:, 0])
    pe = np.concatenate([poly_t[:, 1] - poly_t[:, 0], poly_t[:, 2] - poly_t[:, 1], poly_t[:, 0] - poly_t[:, 2]])
    out = []
    for v, q in zip(verts, quats):
        r = quat_to_matrix(q[None])[0]
        axes = np.concatenate([r.T, pn, np.cross(r.T[:, None], pe[None]).reshape(-1, 3)])
        out.append(sat_depth(v, poly_v, axes))
    return np.array(out)


def energy(run: rc.ContactRun) -> np.ndarray:
    """The box's total energy per step: kinetic, rotational and potential."""
    tr = run.trajectory
    return rigid.kinetic_energy(np.array([MASS]), MOMENTS[None], tr.velocities[:, 0], tr.quats[:, 0],
                                tr.omega[:, 0]) + MASS * G * tr.centres[:, 0, 2]


def drop_on_ridge(x0: float, faces: bool, steps: int = 288) -> rc.ContactRun:
    """The box dropped 0.15 m crosswise onto the prism's ridge, its centre x0 off it, with or without `faces`."""
    _, tris = prism()
    return rc.simulate([MASS], [MOMENTS], [HULL], [[x0, 0, 0.3 + 0.1 + 0.15]], [[0, 0, 0]], [[1, 0, 0, 0]],
                       [[0, 0, 0]], 1 / 192, steps, surfaces=rc.Surfaces(0.0, tris), restitution=0.3, friction=0.5,
                       faces=[FACES] if faces else None)


def test_a_box_dropped_across_a_ridge_rests_on_it_never_inside_losing_energy():
    """A box dropped 0.15 m crosswise (90°) onto a prism's ridge, centred: it stops on the ridge, its bottom face
    at the ridge's height (closed form 0.3 m; measured within 3e-7 m), never inside the prism (SAT depth ≤ 2.4e-5 m,
    the contact tolerance 2.7e-5 m), the energy never rising (largest rise 2.2e-9 J of 10.8 J); vertex contacts
    alone let it sink 0.23 m into the prism."""
    run = drop_on_ridge(0.0, True)
    v, tris = prism()
    verts = box_vertices(run)
    depth = depth_in(verts, v, tris, run.trajectory.quats[:, 0])
    e = energy(run)
    bottom = verts[-48:, :, 2].min(axis=1)
    print(f"box on a ridge: deepest {depth.max():.1e} m, bottom at rest {bottom.min():.7f}..{bottom.max():.7f} "
          f"(ridge 0.3), largest energy rise {np.diff(e).max():.1e} J of {e[0]:.3f}")
    assert depth.max() <= TOL
    assert np.abs(bottom - 0.3).max() < 1e-4
    assert np.diff(e).max() <= 1e-6 * e[0]


def test_off_the_ridge_the_box_tips_off_it_and_never_gets_inside():
    """Dropped 6 cm off the ridge the box tips off it (the contact's torque) and slides down the side onto the
    ground, at every step no deeper in the prism than the tolerance (measured ≤ 9e-6 m), the energy never rising
    by more than 1e-4 of it from a step to the next (measured 7.7e-5: the push-outs lift a little)."""
    run = drop_on_ridge(0.06, True)
    v, tris = prism()
    verts = box_vertices(run)
    depth = depth_in(verts, v, tris, run.trajectory.quats[:, 0])
    e = energy(run)
    tilt = np.degrees(np.arccos(np.clip(np.abs(quat_to_matrix(run.trajectory.quats[-1, 0]))[2, 2], -1, 1)))
    print(f"box off the ridge: deepest {depth.max():.1e} m, centre ends at x = {run.trajectory.centres[-1, 0, 0]:.3f}, "
          f"tilt {tilt:.1f}°, lowest vertex {verts[-1, :, 2].min():.1e}, largest energy rise {np.diff(e).max():.1e}")
    assert depth.max() <= 1.05 * TOL
    assert run.trajectory.centres[-1, 0, 0] > 0.2 and abs(verts[-1, :, 2].min()) < 1e-4  # off, on the ground
    assert np.diff(e).max() <= 1e-4 * e[0]


def test_vertex_contacts_alone_let_the_box_sink_onto_the_ridge():
    """The same drop without `faces`: the box's vertices miss the ridge and it sinks into the prism (the ridge
    assertion above fails: 0.2 m deep)."""
    run = drop_on_ridge(0.0, False, steps=192)
    v, tris = prism()
    depth = depth_in(box_vertices(run), v, tris, run.trajectory.quats[:, 0])
    print(f"vertices only: deepest in the prism {depth.max():.3f} m")
    assert depth.max() > 100 * TOL


@pytest.mark.parametrize("faces", [True, False], ids=["features", "vertices only"])
def test_a_box_dropped_on_a_spike_stops_at_the_tip(faces):
    """A box dropped flat 0.3 m onto a thin spike under its middle (e = 0): with `faces` the tip meets the bottom
    face at the free-fall time √(2h/g) (measured within 1e-9 s), the face stops at the tip's height 0.5 m (the tip
    within 1e-4 m of the face over the next 0.05 s; measured 6.1e-5 m) and the tip is never inside the box by more
    than the tolerance at any step (measured 2.1e-5 m; the box then tips off the tip, 1.5 cm off its centre);
    vertex contacts alone let the box fall over the tip (inside by more than 5 cm; measured 9.8 cm)."""
    _, tris = spike()
    tip = tris[0, 2]
    h0 = 0.3
    run = rc.simulate([MASS], [MOMENTS], [HULL], [[0, 0, 0.5 + 0.1 + h0]], [[0, 0, 0]], [[1, 0, 0, 0]], [[0, 0, 0]],
                      1 / 192, 144, surfaces=rc.Surfaces(None, tris), restitution=0.0, friction=0.8,
                      faces=[FACES] if faces else None)
    tr = run.trajectory
    local = np.einsum("sji,sj->si", quat_to_matrix(tr.quats[:, 0]), tip - tr.centres[:, 0])
    inside = np.maximum((np.array(BOX) / 2 - np.abs(local)).min(axis=1), 0.0)
    t_hit = math.sqrt(2 * h0 / G)
    first = run.impacts[0][1] if run.impacts else math.inf
    soon = (tr.times > t_hit + 0.005) & (tr.times < t_hit + 0.05)
    gap = local[soon, 2] + BOX[2] / 2
    print(f"spike ({'features' if faces else 'vertices only'}): first impact {first:.9f} s (√(2h/g) = "
          f"{t_hit:.9f}), tip to the face just after {np.abs(gap).max():.1e}, deepest {inside.max():.1e}")
    if not faces:
        assert inside.max() > 0.05
        return
    assert abs(first - t_hit) < 1e-6
    assert np.abs(gap).max() < 1e-4
    assert inside.max() <= TOL


@pytest.mark.parametrize("faces", [True, False], ids=["features", "vertices only"])
def test_a_box_sliding_edge_first_into_a_bar_edge_rebounds_by_restitution(faces):
    """A box turned 36.9° about z (a corner ahead on its centre's line) slides frictionless along x on the ground,
    its leading vertical edge into the sharp edge of a horizontal bar at its centre's height (the box's vertices
    pass above and below the bar): with `faces` it stops there and rebounds at −e·v0 with no spin (closed form:
    the normal through the centre; measured within 5e-10 m/s, |ω| 4.8e-9 rad/s), never past the bar's edge by more
    than the tolerance (measured 0); vertex contacts alone run into it (5.2 cm)."""
    x_edge, zc, v0, e = 0.5, 0.1, 1.0, 0.5
    bar_v = np.array([[x_edge, -1, zc], [x_edge + 0.1, -1, zc + 0.02], [x_edge + 0.1, -1, zc - 0.02],
                      [x_edge, 1, zc], [x_edge + 0.1, 1, zc + 0.02], [x_edge + 0.1, 1, zc - 0.02]])
    bar = convex_triangles(bar_v, [[0, 1, 2], [3, 5, 4], [0, 3, 4], [0, 4, 1], [0, 2, 5], [0, 5, 3], [1, 4, 5],
                                   [1, 5, 2]])
    turn = math.atan2(BOX[1], BOX[0])  # the corner (a/2, −b/2) onto +x: the leading edge through the centre's line
    c, s = math.cos(turn), math.sin(turn)
    q0 = matrix_to_quat(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]))
    lead = float((HULL @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]).T)[:, 0].max())
    run = rc.simulate([MASS], [MOMENTS], [HULL], [[0, 0, BOX[2] / 2]], [[v0, 0, 0]], [q0], [[0, 0, 0]], 1 / 192,
                      144, surfaces=rc.Surfaces(0.0, bar), restitution=e, friction=0.0,
                      faces=[FACES] if faces else None)
    tr = run.trajectory
    front = tr.centres[:, 0, 0] + lead
    print(f"edge into a bar edge ({'features' if faces else 'vertices only'}): front reaches "
          f"{front.max():.6f} (edge at {x_edge}), ends with v = {tr.velocities[-1, 0].round(9)} "
          f"(−e·v0 = {-e * v0}), |ω| {np.abs(tr.omega[-1, 0]).max():.1e}")
    if not faces:
        assert front.max() > x_edge + 100 * TOL  # into the bar (measured 5.2 cm)
        return
    assert front.max() <= x_edge + TOL
    assert abs(tr.velocities[-1, 0, 0] + e * v0) < 1e-6 and np.abs(tr.omega[-1, 0]).max() < 1e-6

"""A box baked by keyanim.bake_rigid_body onto a ridge (a triangular prism mesh collider) crosswise, evaluated through
Blender at every frame: the box's edges rest on the ridge's edge (core.dynamics.edge_contact), never deeper in the
prism than the tolerance by the separating-axis theorem on Blender's evaluated meshes, its bottom face at the
ridge's height."""

from __future__ import annotations

import bpy
import numpy as np

from .test_bodies import box


def world_vertices(obj: bpy.types.Object) -> np.ndarray:
    """The evaluated mesh's vertices in world space."""
    m = np.array(obj.matrix_world)
    co = np.array([tuple(v.co) for v in obj.data.vertices])
    return co @ m[:3, :3].T + m[:3, 3]


def sat_depth(a: np.ndarray, b: np.ndarray, axes: np.ndarray) -> float:
    """Penetration depth of two convex point sets' hulls along the least-overlap axis among `axes` (0 apart)."""
    axes = axes[np.linalg.norm(axes, axis=1) > 1e-9]
    axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    pa, pb = a @ axes.T, b @ axes.T
    return max(0.0, float(np.minimum(pa.max(axis=0) - pb.min(axis=0), pb.max(axis=0) - pa.min(axis=0)).min()))


def test_a_box_baked_across_a_ridge_rests_on_it_never_inside(keyanim, clean_scene):
    """Dropped 0.15 m crosswise onto the ridge of a prism (0.6 m wide, 0.3 m high) with the ground on: evaluated
    through Blender at every frame the box is never deeper in the prism than 1e-4 m (measured 3.8e-8 m; the
    contact tolerance 2.7e-5 m plus the keys' fit), and rests with its bottom face at the ridge's height 0.3 m
    (measured within 3e-7 m). With vertex contacts only the box sank 0.23 m into it (tests/core/test_rigid_edges)."""
    crate = box("Crate", (0.4, 0.3, 0.2))
    crate.location = (0.0, 0.0, 0.55)
    pv = [(-0.3, -1, 0), (0.3, -1, 0), (0, -1, 0.3), (-0.3, 1, 0), (0.3, 1, 0), (0, 1, 0.3)]
    mesh = bpy.data.meshes.new("Ridge")
    mesh.from_pydata(pv, [], [(0, 1, 2), (3, 5, 4), (0, 2, 5, 3), (1, 4, 5, 2), (0, 3, 4, 1)])
    ridge = bpy.data.objects.new("Ridge", mesh)
    bpy.context.scene.collection.objects.link(ridge)
    keyanim.bake_rigid_body(crate, frame_start=1, frame_end=49, density=300.0, ground=True, colliders=[ridge],
                            tolerance=1e-5)
    pv = np.array(pv, float)
    tri = np.array([[0, 1, 2], [3, 5, 4], [0, 2, 5], [1, 4, 5], [0, 3, 4]])
    pn = np.cross(pv[tri[:, 1]] - pv[tri[:, 0]], pv[tri[:, 2]] - pv[tri[:, 0]])
    pe = np.array([pv[j] - pv[i] for i, j in ((0, 1), (1, 2), (2, 0), (0, 3), (1, 4), (2, 5))])
    depth, bottom = [], []
    for f in range(1, 50):
        bpy.context.scene.frame_set(f)
        v = world_vertices(crate)
        r = np.array(crate.matrix_world)[:3, :3]
        r = r / np.linalg.norm(r, axis=0)
        axes = np.concatenate([r.T, pn, np.cross(r.T[:, None], pe[None]).reshape(-1, 3)])
        depth.append(sat_depth(v, pv, axes))
        bottom.append(v[:, 2].min())
    depth, bottom = np.array(depth), np.array(bottom)
    report = bpy.context.scene.keyanim.last_report
    print(f"crate baked across a ridge: deepest in the prism {depth.max():.1e} m, bottom over the last 10 frames "
          f"{bottom[-10:].min():.7f}..{bottom[-10:].max():.7f} (ridge 0.3); report: {report.splitlines()[-1][:80]}")
    assert "Ridge" in report
    assert depth.max() <= 1e-4
    assert np.abs(bottom[-10:] - 0.3).max() < 1e-4

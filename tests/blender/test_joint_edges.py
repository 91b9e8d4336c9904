"""A jointed rod baked onto a sharp ridge (keyanim.bake_rigid_body of a body on keyanim.add_joint with a prism mesh
collider, issue 17): the rod's edges collide with the ridge's edge, not only its vertices with the ridge's faces.
Evaluated through Blender's keys at every step (frames and sub-frames), the ridge's line never lies inside the rod by
more than the key tolerance's reach (an independent inside-the-box test of points along the ridge), and the rod comes
to rest on it; by its vertices alone the ridge would pass 0.07 m into it (tests/core/test_joint_edges.py)."""

from __future__ import annotations

import math

import bpy
import numpy as np

from .conftest import module
from .test_bodies import box
from .test_joints_bake import hanging_rods

SIZE = (0.125, 0.125, 1.0)  # the rod's edge lengths in its frame (its length along z), float32-exact
DENSITY = 500.0
TOLERANCE = 1e-5
RIDGE_X, RIDGE_Z = 0.6, -0.3


def ridge(name: str, x: float = RIDGE_X, top: float = RIDGE_Z, half: float = 0.2, base: float = -0.6,
          width: float = 0.5) -> bpy.types.Object:
    """A triangular prism along y: its sharp top edge at (x, ·, top), its base 2·half wide at z = base."""
    verts = [(x - half, -width, base), (x + half, -width, base), (x, -width, top),
             (x - half, width, base), (x + half, width, base), (x, width, top)]
    faces = [(0, 1, 2), (3, 5, 4), (0, 3, 4, 1), (1, 4, 5, 2), (2, 5, 3, 0)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def ridge_inside(rod: bpy.types.Object, points: np.ndarray) -> float:
    """How deep the deepest of the world `points` lies inside the rod's box as Blender evaluates it now (≤ 0:
    outside)."""
    m = np.array(rod.matrix_world)
    rot = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0)
    local = (points - m[:3, 3]) @ rot
    return float((np.array(SIZE) / 2 - np.abs(local)).min(axis=1).max())


def test_a_jointed_rod_baked_onto_a_ridge_never_sinks_into_it(keyanim, clean_scene):
    sub = module("keyanim_addon.blender.dynamics.joint_bake").SUBSTEPS
    base = box("Base", (0.3, 0.3, 0.1), offset=(0.0, 0.0, 0.05))
    rods, pivots = hanging_rods([-math.pi / 2], size=SIZE)  # released level, along x from the origin
    rods[0].keyanim_body.restitution, rods[0].keyanim_body.friction = 0.0, 0.5
    collider = ridge("Ridge")
    keyanim.add_joint(rods[0], base, "HINGE", axis="Y", use_pivot=True, pivot=tuple(pivots[0]))
    frames = 12
    keyanim.bake_rigid_body(rods, frame_start=1, frame_end=frames + 1, density=DENSITY, tolerance=TOLERANCE,
                            colliders=[collider])
    line = np.stack([np.full(2001, RIDGE_X), np.linspace(-0.5, 0.5, 2001), np.full(2001, RIDGE_Z)], axis=1)
    steps = 1.0 + np.arange(frames * sub + 1) / sub
    deep = []
    for f in steps:
        bpy.context.scene.frame_set(int(f), subframe=float(f - int(f)))
        deep.append(ridge_inside(rods[0], line))
    deep = np.array(deep)
    touch = np.flatnonzero(deep > -1e-3)
    report = bpy.context.scene.keyanim.last_report
    print(f"rod baked onto a ridge: within 1 mm of it from frame {steps[touch[0]] if len(touch) else None}, ridge "
          f"inside the rod at most {deep.max():+.1e} m, gap over the last frame {-deep[-sub:].max():.1e} m; "
          f"report: {report!r}")
    assert len(touch) and steps[touch[0]] < frames  # it reaches the ridge
    assert deep.max() < 2 * TOLERANCE  # measured −3.9e-9 m (5.0.1), −1.7e-9 m (4.3): outside; key tolerance 1e-5
    assert np.abs(deep[-sub:]).max() < 2 * TOLERANCE  # it rests on the ridge: gap measured 3.9e-9 m
    assert "Ridge" in report

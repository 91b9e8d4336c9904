"""Links of a jointed chain colliding with each other in the rigid bake (issue 17): three box links on hinges
(keyanim.add_joint), the last folding down onto the first, with no ground or collider (so the links' impacts alone
make the bake key every step and are listed as on another body); baked, and evaluated through Blender at every step, no
corner of either link is inside the other by more than the key tolerance's reach (an independent inside-the-box test
of the corners), and comes to rest on it (it sinks 0.02 m into it without the links' contacts: test_joint_links)."""

from __future__ import annotations

import json

import bpy
import numpy as np
from mathutils import Matrix

from .conftest import module
from .test_joints_bake import DENSITY, box

SIZES = [(1.0, 0.1, 0.1), (0.1, 0.1, 0.5), (0.8, 0.06, 0.1)]
CENTRES = [(0.5, 0.0, 0.0), (1.0, 0.0, 0.3), (0.6, 0.0, 0.6)]


def depth_inside(wa: np.ndarray, size_a, wb: np.ndarray, size_b) -> np.ndarray:
    """How deep the deepest corner of box a (world matrices (F, 4, 4), edge lengths size_a) is inside box b, per
    frame (≤ 0: outside)."""
    c = np.array(np.meshgrid(*[(-s / 2, s / 2) for s in size_a])).reshape(3, -1).T
    p = np.einsum("fij,kj->fki", wa[:, :3, :3], c) + wa[:, None, :3, 3]
    rb = wb[:, :3, :3] / np.linalg.norm(wb[:, :3, :3], axis=1, keepdims=True)
    local = np.einsum("fji,fkj->fki", rb, p - wb[:, None, :3, 3])
    return (np.array(size_b) / 2 - np.abs(local)).min(axis=2).max(axis=1)


def test_a_folding_chains_last_link_lands_on_its_first_and_stays_outside(keyanim, clean_scene):
    bake = module("keyanim_addon.blender.dynamics.joint_bake")
    post = box("Post", (0.1, 0.1, 0.1), offset=(-0.1, 0.0, 0.0))
    links = []
    for k, (size, centre) in enumerate(zip(SIZES, CENTRES)):
        link = box(f"Link{k}", size)
        link.matrix_world = Matrix.Translation(centre)
        links.append(link)
    bpy.context.view_layer.update()
    keyanim.add_joint(links[0], post, "HINGE", axis="Y", use_pivot=True, pivot=(0.0, 0.0, 0.0), use_limits=True,
                      angle_min=-1.0, angle_max=0.0)
    keyanim.add_joint(links[1], links[0], "HINGE", axis="Y", use_pivot=True, pivot=(1.0, 0.0, 0.05),
                      use_limits=True, angle_min=-0.6, angle_max=0.0)
    keyanim.add_joint(links[2], links[1], "HINGE", axis="Y", use_pivot=True, pivot=(1.0, 0.0, 0.6))
    frames = 24
    keyanim.bake_rigid_body(links, frame_start=1, frame_end=frames + 1, density=DENSITY, tolerance=1e-5,
                            velocity=(0.0, 0.0, 0.0))  # no ground or collider: only the links' own contacts
    sub = bake.SUBSTEPS
    steps = 1.0 + np.arange(frames * sub + 1) / sub
    w = []
    for f in steps:
        bpy.context.scene.frame_set(int(f), subframe=float(f - int(f)))
        w.append([np.array(o.matrix_world) for o in links])
    w = np.array(w)
    deep = np.maximum(depth_inside(w[:, 2], SIZES[2], w[:, 0], SIZES[0]),
                      depth_inside(w[:, 0], SIZES[0], w[:, 2], SIZES[2]))
    contacts = json.loads(bpy.context.scene["keyanim_rigid_contacts"])
    fell = w[-1, 2, 2, 3] - w[0, 2, 2, 3]
    print(f"folding chain baked: link 2 dropped {fell:+.3f} m, {len(contacts)} impacts on link 0 (the first at frame "
          f"{contacts[0]['frame']:.3f}, {contacts[0]['speed']:.3f} m/s); at rest {-deep[-16:].max():.1e} m above it; "
          f"deepest corner inside the other {deep.max():+.1e} m")
    assert len(contacts) >= 2 and fell < -0.2  # it folded down onto link 0 and bounced (the body's restitution)
    assert {c["collider"] for c in contacts} == {module("operators.bodies").LINK}   # listed as on another body
    assert deep.max() < 2e-5  # measured 6.5e-6 m (key tolerance 1e-5 rad, reach about 1 m)
    assert np.abs(deep[-16:]).max() < 2e-5  # it rests on it

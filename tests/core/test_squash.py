"""Squash and stretch: volume exactly kept, stretch from velocity along an axis, clamping, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from keyanim_addon.core.dynamics import squash


def test_volume_scale_keeps_the_volume_on_every_axis():
    s = np.geomspace(0.2, 5.0, 101)
    for k, axis in enumerate("XYZ"):
        scales = squash.volume_scale(s, axis)
        assert np.allclose(scales[:, k], s) and np.allclose(np.delete(scales, k, axis=1), 1 / np.sqrt(s)[:, None])
        err = np.abs(squash.volume_ratio(scales) - 1).max()
        assert err < 1e-15


def test_stretch_from_velocity_uses_the_component_along_the_axis():
    v = np.array([[0.0, 0.0, -4.0], [3.0, 0.0, 0.0], [0.0, 0.0, 40.0], [1.0, 1.0, 1.0]])
    s = squash.stretch_from_velocity(v, [0, 0, 2.0], gain=0.1, max_stretch=1.8)
    assert np.allclose(s, [1.4, 1.0, 1.8, 1.1])


def test_one_sided_velocities_keep_the_speed_through_a_bounce():
    before, after = np.array([[0.0, 0.0, -12.0]]), np.array([[0.0, 0.0, 12.0]])
    s = squash.stretch_from_velocity(before, [0, 0, 1], 0.05, 3.0, velocity_after=after)
    assert np.allclose(s, 1.6)


def test_factor_is_clamped_both_ways():
    assert np.allclose(squash.clamp_factor([0.1, 0.8, 3.0], 2.0), [0.5, 0.8, 2.0])


@pytest.mark.parametrize("call, reason", [
    (lambda: squash.volume_scale([1.0, 0.0]), "positive"),
    (lambda: squash.volume_scale([1.0], "W"), "axis"),
    (lambda: squash.stretch_from_velocity(np.zeros((2, 3)), [0, 0, 0], 1.0), "non-zero"),
    (lambda: squash.stretch_from_velocity(np.zeros((2, 2)), [0, 0, 1], 1.0), r"\(N, 3\)"),
    (lambda: squash.stretch_from_velocity(np.zeros((2, 3)), [0, 0, 1], -1.0), "gain"),
    (lambda: squash.clamp_factor([1.0], 0.5), "at least 1"),
    (lambda: squash.clamp_factor([np.nan]), "positive"),
])
def test_bad_input_raises_value_error(call, reason):
    with pytest.raises(ValueError, match=reason):
        call()


def test_squash_along_a_direction_keeps_the_volume_and_is_the_axis_scale_rotated():
    rng = np.random.default_rng(3)
    d = np.array([1.0, -2.0, 0.5])
    e = d / np.linalg.norm(d)
    # an orthonormal frame with e as its Z axis: squash_along = R diag(1/√s, 1/√s, s) R^T
    a = np.cross(e, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    rot = np.stack([a, np.cross(e, a), e], 1)
    pts = rng.normal(size=(50, 3))
    for s in (0.4, 1.0, 2.5):
        want = pts @ rot @ np.diag(squash.volume_scale(s, "Z")) @ rot.T
        assert np.abs(squash.squash_along(pts, s, d) - want).max() < 1e-14      # measured 4.4e-16
        jac = np.stack([squash.squash_along(np.eye(3)[k:k + 1], s, d)[0] for k in range(3)], 1)
        assert abs(np.linalg.det(jac) - 1.0) < 1e-14                              # the volume is kept
    moved = squash.squash_along(pts, 2.0, d, pivot=[1.0, 2.0, 3.0])
    assert np.allclose(squash.squash_along([[1.0, 2.0, 3.0]], 2.0, d, [1.0, 2.0, 3.0]), [[1.0, 2.0, 3.0]])
    assert np.allclose(moved - [1.0, 2.0, 3.0], squash.squash_along(pts - [1.0, 2.0, 3.0], 2.0, d))


def test_motion_directions_are_unit_sign_consistent_and_fill_the_stops():
    v = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -3.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0],
                  [0.0, 0.0, 2.0], [4.0, 0.0, 4.0]])
    d = squash.motion_directions(v)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    # the bounce (-z to +z) keeps one sign; the stops take their nearest moving neighbour's direction
    assert np.allclose(d[:5], [[0, 0, -1]] * 5)
    assert np.allclose(d[5], -np.array([1.0, 0.0, 1.0]) / np.sqrt(2))
    with pytest.raises(ValueError, match="does not move"):
        squash.motion_directions(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="non-zero"):
        squash.squash_along(np.zeros((1, 3)), 2.0, [0.0, 0.0, 0.0])

"""Squash and stretch: volume exactly kept, stretch from velocity along an axis, clamping, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from keyanim_addon.core import squash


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

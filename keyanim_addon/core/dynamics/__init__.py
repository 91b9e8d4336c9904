"""Dynamics and soft objects (course sections 8 and 9): particles under forces and springs, and squash and
stretch that keeps the volume.

Modules:
- ``particles``: Particles under forces: gravity, point fields, drag, springs between particles and to a moving
  anchor. Public: gravity, point_field, drag, springs, combine, Plane, Impacts, integrate, steps_for, check_spring,
  follow_through, fit_trajectory, fit_with_breaks.
- ``squash``: Squash and stretch that keeps the volume (Disney): scale s along one axis, 1/√s across it. Public:
  axis_index, volume_scale, stretch_from_velocity, clamp_factor, volume_ratio, motion_directions, squash_along,
  stretch_from_speed.
"""

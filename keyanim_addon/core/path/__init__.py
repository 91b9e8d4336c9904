"""Parametric keyframing in object space and arc-length reparametrization (course sections 3 and 4): the course's
blendings of keyed values (Hermite, Catmull-Rom, cardinal, parabolic, B-spline, Bézier) and retiming by arc length.

Modules:
- ``arclength``: Arc length of a keyed path (course section 4): chords or adaptive Gauss-Legendre, its inverse, and
  retiming. Public: Curve, ArcLengthTable, arc_length, SpeedProfile, speed_profile, Retiming, retime, FittedMotion,
  fit_retimed, measured_speed, hermite_proxy, Proxy, fit_parameter.
- ``blending``: Parametric blending of keyed values in R^m (course section 3), each also as per-segment Hermite
  data. Public: power_basis, linear, sine_ease, sinusoidal, quadratic, cubic, hermite, parabolic, bezier,
  bezier_derivative, bspline, Segments, linear_segments, sine_segments, quadratic_segments, cubic_segments,
  hermite_segments, parabolic_segments, catmull_rom_segments, bspline_segments, bezier_curve_segments,
  path_segments, key_slopes, BlenderChannel, KeyedPath, split_blender_segment, bezier_curve_keys.
"""

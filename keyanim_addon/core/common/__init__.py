"""Pieces several topics share: fitting few-knot C1 Hermite curves to a function of time, and sRGB transfer
functions for images.

Modules:
- ``colour``: sRGB transfer functions (IEC 61966-2-1) and colour encodings of images, float32, numpy only. Public:
  srgb_to_linear, linear_to_srgb, decode_image, encode_image.
- ``hermite_fit``: Fit a C1 piecewise-cubic Hermite with few shared knots to a vector function of time. Public:
  hermite_eval, fit_hermite.
- ``points``: the (N, 3) finite-points check of the deformation functions. Public: as_points.
"""

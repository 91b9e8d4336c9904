"""Kinegraphs (course section 2): weights α(T) between two keys for any keyed parameter (hold, linear, eases,
sketched, spline slopes, jumps, ease durations in frames) and their exact native key forms.

Modules:
- ``graphs``: Kinegraphs: weights α(T) over normalized time between two keys, and their exact native key forms.
  Public: hermite, dhermite, hermite_values, pchip_slopes, ease_duration_profile, alpha, dalpha, auto_slopes,
  NativeForm, native_form, KeyPlan, plan_keys.
"""

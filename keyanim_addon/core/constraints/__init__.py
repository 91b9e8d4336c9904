"""Constraints (course section 6): conditions on parameter values (equal, min, max, aim, on a path, in a plane,
on top), solved together per frame with contradictions reported.

Empty until its issue lands: the solver and each constraint as a projection with a residual.
"""

"""Operators, one module per area: each validates its input, calls the core and writes through keyanim_addon.blender."""

"""Reading and writing Blender data: F-curves and keys, node groups, rigs; version differences in compat."""

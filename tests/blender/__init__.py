"""Blender tests: the installed extension in the bpy wheel or a Blender executable, against the core."""

"""KeyAnim's tests: core/ (no bpy) and blender/ (inside Blender), collected together or apart."""

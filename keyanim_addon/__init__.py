"""KeyAnim's library: the bpy-free core, the Blender-side writers, settings, panels and the Python API."""

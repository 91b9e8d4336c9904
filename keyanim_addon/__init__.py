"""KeyAnim's library, in layers: `core/` (the maths, bpy-free), `blender/` (reading and writing Blender data),
`ui/` (panels, menus, the settings root) and `api/` (the Python API, a module per topic); the operators live in
`operators/`, between the writers and the UI."""

VERSION = (0, 1, 0)
"""The extension's version (blender_manifest.toml says the same; a test checks it)."""

"""The maths of KeyAnim, one module per course topic: numpy only, never bpy."""

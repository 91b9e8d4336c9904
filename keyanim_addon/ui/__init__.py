"""What the user sees, per course topic: panels in the KeyAnim sidebar tab, menu entries where Blender puts
their kind, previews. ``base`` holds the panel mixins, the root panels and ``registrar``; ``props`` the settings
root ``Scene.keyanim``. A UI module may import operators (to draw their buttons), never the other way round."""

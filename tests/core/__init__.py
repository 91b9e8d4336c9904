"""Core tests: the maths against closed forms and independent libraries, no bpy."""

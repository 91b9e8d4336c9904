"""Kinematics operators (course section 7): DH chains and the IK bake (``chain``), envelope skinning
(``skinning``)."""

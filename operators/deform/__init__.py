"""Deformer operators (course sections 10 to 12): Barr's taper, twist and bend (``barr``), FFD and EFFD (``ffd``)."""

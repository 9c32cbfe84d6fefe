"""The chamfer geometry is self-consistent: a chamfer angle strictly between 0 and 90 deg,
insertion and lateral axes distinct, and Z_D <= Z_E < Z_R(t_f) (applied while loading).

Passes::

    chamfer_end_depth: 3.25 cm, slot_end_depth: 5 cm, reference_final_depth: 8 cm

Fails::

    chamfer_end_depth: 3.25 cm, slot_end_depth: 5 cm, reference_final_depth: 4 cm
"""

ID = "chamfer-geometry"
SEVERITY = "error"
check = None

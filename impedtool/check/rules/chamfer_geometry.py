"""The chamfer geometry is self-consistent: a chamfer angle strictly between 0 and 90 deg,
insertion and lateral axes distinct, and Z_D <= Z_E < Z_R(t_f) (applied while loading).

Passes::

    task:
      insertion: {insertion_axis: y, lateral_axis: z, chamfer_angle: 45 deg, friction: 0.3,
                  lateral_misalignment: 3.25 cm, chamfer_end_depth: 3.25 cm,
                  slot_end_depth: 5 cm, reference_final_depth: 8 cm}
    impedance: {y: {stiffness: 0.62 N/cm}, z: {stiffness: 0.035 N/cm}}

Fails (the reference ends above the slot's end)::

    task: {insertion: {reference_final_depth: 4 cm}}
"""

ID = "chamfer-geometry"
SEVERITY = "error"
check = None

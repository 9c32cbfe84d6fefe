name: lateral-axis-without-stiffness
task:
  insertion:
    insertion_axis: z
    lateral_axis: y
    chamfer_angle: 30 deg
    friction: 0.3
    lateral_misalignment: 5 mm
    chamfer_end_depth: 1 cm
    slot_end_depth: 2 cm
    reference_final_depth: 3 cm
impedance:
  z: {stiffness: 1 N/cm}

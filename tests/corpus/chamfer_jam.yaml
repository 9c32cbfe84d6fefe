name: chamfer-jam
task:
  insertion:
    insertion_axis: y
    lateral_axis: z
    chamfer_angle: 45 deg
    friction: 0.3
    lateral_misalignment: 3.25 cm
    chamfer_end_depth: 3.25 cm
    slot_end_depth: 5.0 cm
    reference_final_depth: 8.0 cm
impedance:
  y: {stiffness: 0.18 N/cm, damping: 3.5 N*s/cm}
  z: {stiffness: 0.18 N/cm, damping: 3.5 N*s/cm}

name: inconsistent-chamfer
task:
  insertion:
    chamfer_angle: 45 deg
    friction: 0.3
    lateral_misalignment: 1 cm
    chamfer_end_depth: 3 cm
    slot_end_depth: 5 cm
    reference_final_depth: 4 cm

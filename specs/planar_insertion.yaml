# The report's planar chamfered insertion (section 4.1.2, figure 4-2) with the design of
# its first experiment (eq. 4-20). The experiments' axes were rotated so that the reference
# trajectory runs along Y: Y is the insertion axis and Z the lateral one.
name: planar-chamfer-insertion
description: >
  Aluminium peg into a 45 deg chamfered slot, 3.25 cm lateral misalignment
  (report section 4.1.2, experiment 1: K_y/K_z = 17.5, succeeds).
task:
  force_limit: 10 N
  axes:
    z: {max_velocity_error: 0.2 cm/s, force_limit: 8 N}
    y: {max_velocity_error: 0.2 cm/s}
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
  y: {stiffness: 0.62 N/cm, damping: 1.5 N*s/cm}
  z: {stiffness: 0.035 N/cm, damping: 1.5 N*s/cm, inertia: 0 kg}
  rotational: {stiffness: 1000 N*m/rad, damping: 100 N*m*s/rad}

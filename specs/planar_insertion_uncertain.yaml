# The report's planar chamfered insertion (section 4.1.2, figure 4-2) as the report actually
# had to design it: "the coefficient of friction is unknown since it is very dependent on the
# surface finish of the slot and peg" (4.1.2). Friction is a range here, and `impedtool design`
# meets every constraint at its worst end: at friction 0.5 the chamfer needs K_y/K_z above
# 0.684 * 1.5 / 0.5 = 2.05 (eq. 4-18 as corrected), where the report's experiments concluded
# "the stiffness ratio should be greater than 1.8". Y is the insertion axis, Z the lateral one.
name: planar-chamfer-insertion-uncertain-friction
description: >
  Aluminium peg into a 45 deg chamfered slot, 3.25 cm lateral misalignment, friction known
  only to lie in 0.2..0.5; the design of the report's experiment 1 (K_y/K_z = 17.5).
task:
  force_limit: 10 N
  axes:
    z: {max_velocity_error: 0.2 cm/s, force_limit: 8 N}
    y: {max_velocity_error: 0.2 cm/s}
  insertion:
    insertion_axis: y
    lateral_axis: z
    chamfer_angle: 45 deg
    friction: 0.2..0.5
    lateral_misalignment: 3.25 cm
    chamfer_end_depth: 3.25 cm
    slot_end_depth: 5.0 cm
    reference_final_depth: 8.0 cm
impedance:
  y: {stiffness: 0.62 N/cm, damping: 1.5 N*s/cm}
  z: {stiffness: 0.035 N/cm, damping: 1.5 N*s/cm, inertia: 0 kg}
  rotational: {stiffness: 1000 N*m/rad, damping: 100 N*m*s/rad}

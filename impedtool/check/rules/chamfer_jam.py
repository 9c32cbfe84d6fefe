"""The peg slides along the chamfer instead of sticking (eq. 4-13 at point D).

Needs K_ins (Z_R - Z_D)(cos t - mu sin t) > K_lat Y_mis (sin t + mu cos t). Reported at the
friction, with the largest friction the design tolerates and the ratio it would need.

Passes (max friction 0.93)::

    task: {insertion: {insertion_axis: y, lateral_axis: z, chamfer_angle: 45 deg,
           friction: 0.3, lateral_misalignment: 3.25 cm, chamfer_end_depth: 3.25 cm,
           slot_end_depth: 5 cm, reference_final_depth: 8 cm}}
    impedance: {y: {stiffness: 0.62 N/cm}, z: {stiffness: 0.035 N/cm}}

Fails (the report's experiment 4, max friction 0.19)::

    impedance: {y: {stiffness: 0.18 N/cm}, z: {stiffness: 0.18 N/cm}}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.analysis.requirements import judged_geometry
from impedtool.check.context import RuleContext, RuleFinding

ID = "chamfer-jam"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    ins = ctx.requirements.insertion
    geometry = judged_geometry(ctx.task_design)
    if ins is None or geometry is None:
        return
    a = ins.analysis
    path = ("task", "insertion", "friction")
    if a.min_stiffness_ratio is None:
        yield RuleFinding(path, f"friction {geometry.friction:g} >= cot(chamfer angle) "
                            f"= {a.friction_limit:.4g}: every design jams on the chamfer")
    elif a.chamfer_ok is False and a.max_friction is not None and a.max_friction < 0:
        # No friction at all would let this design slide: a negative "tolerance" is no number
        # a reader can use.
        yield RuleFinding(path, f"the design jams on the chamfer at any friction, even none "
                            f"(the largest friction it tolerates by eq. 4-16 is below 0: "
                            f"K_{ins.insertion_axis}/K_{ins.lateral_axis} = "
                            f"{a.stiffness_ratio:.4g}, where friction {geometry.friction:g} "
                            f"needs >= {a.min_stiffness_ratio:.4g})")
    elif a.chamfer_ok is False:
        yield RuleFinding(path, f"friction {geometry.friction:g} jams on the chamfer: "
                            f"the design tolerates up to {a.max_friction:.4g} "
                            f"(K_{ins.insertion_axis}/K_{ins.lateral_axis} = "
                            f"{a.stiffness_ratio:.4g}, needs >= "
                            f"{a.min_stiffness_ratio:.4g}; eq. 4-16)")

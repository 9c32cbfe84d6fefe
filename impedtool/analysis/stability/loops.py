"""One entry point per question about a single-arm contact loop, whichever its controller:
continuous time (:mod:`impedtool.analysis.stability.boundary` on
:func:`~impedtool.analysis.stability.models.contact_model`) or sampled data
(:mod:`impedtool.analysis.stability.sampled`), position- or torque-based."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from impedtool.analysis.stability import sampled
from impedtool.analysis.stability.boundary import (
    DampingSlice,
    DelayMargin,
    damping_slices,
    delay_margin,
    root_count,
)
from impedtool.analysis.stability.models import contact_model
from impedtool.analysis.stability.spectral import RootCount
from impedtool.core.records import ContactLoop


def contact_slices(loop: ContactLoop, delay: float,
                   dampings: Sequence[float] | NDArray[np.float64]) -> Sequence[DampingSlice]:
    """The stable stiffness intervals at each damping, at delay ``delay``."""
    if loop.controller.sampled:
        return sampled.damping_slices(sampled.polynomials(loop, delay), dampings)
    return damping_slices(contact_model(loop).with_delays((delay,)), dampings)


def contact_root_count(loop: ContactLoop, delay: float, damping: float, stiffness: float
                       ) -> RootCount | sampled.SampledRootCount:
    """Unstable roots of the loop at one impedance: Re s > 0, or |z| >= 1 when sampled."""
    if loop.controller.sampled:
        return sampled.polynomials(loop, delay).count(damping, stiffness)
    return root_count(contact_model(loop), damping, stiffness, delays=(delay,))


def contact_delay_margin(loop: ContactLoop, damping: float, stiffness: float, top: float
                         ) -> DelayMargin:
    """The smallest delay at which the design is unstable (searched up to ``top`` when sampled)."""
    if loop.controller.sampled:
        return sampled.delay_margin(loop, damping, stiffness, top)
    return delay_margin(contact_model(loop), damping, stiffness)

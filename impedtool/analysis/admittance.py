"""ros2_controllers' admittance_controller as it runs, in contact: one axis of its update law
at its rate, with its wrench filter, the position servo after it, and the environment.

The law, as ``AdmittanceRule::update`` and ``calculate_admittance_rule`` run it
(ros-controls/ros2_controllers, commit 94e74de35f9d04f313aca8f29df66c3a76004aa7,
``admittance_controller/include/admittance_controller/admittance_rule_impl.hpp``), on one
axis with identity kinematics, every update of period dt:

    F_f[k] = alpha F[k] + (1 - alpha) F_f[k-1]             (process_wrench_measurements:
                                                            filters::exponentialSmoothing,
                                                            alpha = ft_sensor.filter_coefficient,
                                                            0.05 by default)
    a[k]   = (F_f[k] - D v[k-1] - K X[k]) / M - joint_damping v[k-1]
    v[k]   = v[k-1] + a[k] dt,   p[k] = p[k-1] + v[k] dt,  x_d[k] = x_ref + p[k]

with X[k] = x[k] - x_ref the *measured* pose's offset from the reference (the stiffness acts
on the robot's position, not on the admittance's own), D = 2 damping_ratio sqrt(M K), and F the
measured wrench: the environment's force on the tool, -Z_e x in contact. The desired position
x_d goes to the robot's position servo: the spec's manipulator model (Km/(Jm s^2 + Bm s + Km)
with the load, held over the period, its delay exact as in the sampled stability analysis), or
where the spec has none an ideal servo reached by the next update (the position read one
update late). The loop is linear: its one-update transition matrix's spectral radius is below
1 exactly when the exported file is stable there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from impedtool.core.arrays import FloatArray
from impedtool.core.records import ContactLoop, Environment

if TYPE_CHECKING:
    from impedtool.analysis.response import ClosedLoop

UPSTREAM = ("ros-controls/ros2_controllers, commit 94e74de35f9d04f313aca8f29df66c3a76004aa7 "
            "(admittance_controller/include/admittance_controller/admittance_rule_impl.hpp)")
DEFAULT_FILTER_COEFFICIENT = 0.05
"""``ft_sensor.filter_coefficient``'s default in admittance_controller_parameters.yaml at the
same commit."""


@dataclass(frozen=True)
class AdmittanceGains:
    """One axis of the file: its mass, damping D = 2 damping_ratio sqrt(M K), stiffness, and
    the controller's joint_damping (SI)."""

    mass: float
    damping: float
    stiffness: float
    joint_damping: float = 0.0


def transition(gains: AdmittanceGains, rate: float, filter_coefficient: float,
               environment: Environment, servo: ContactLoop | None = None) -> FloatArray:
    """The one-update transition matrix of the loop (see the module's note). ``servo``: the
    spec's position-based loop on the axis (its arm and delay; its environment replaced by
    ``environment``); None: an ideal servo, the position read one update late, the contact a
    spring of ``environment.stiffness`` (its damping and inertia need a servo model)."""
    dt = 1.0 / rate
    alpha = filter_coefficient
    m, d, k, jd = gains.mass, gains.damping, gains.stiffness, gains.joint_damping
    if servo is None:
        # State (F_f, v, p): x[k] = x_d[k-1] = p.
        ff = np.array([1.0 - alpha, 0.0, -alpha * environment.stiffness])
        acc = (ff - d * np.array([0.0, 1.0, 0.0]) - k * np.array([0.0, 0.0, 1.0])) / m \
            - jd * np.array([0.0, 1.0, 0.0])
        v = np.array([0.0, 1.0, 0.0]) + dt * acc
        p = np.array([0.0, 0.0, 1.0]) + dt * v
        return np.vstack([ff, v, p])
    from dataclasses import replace

    # The servo's loop without its inputs: closed_loop's autonomous part.
    return closed_loop(gains, rate, filter_coefficient,
                       replace(servo, environment=environment)).transition


def spectral_radius(matrix: FloatArray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def closed_loop(gains: AdmittanceGains, rate: float, filter_coefficient: float,
                servo: ContactLoop, substeps: int = 1, description: str = "") -> ClosedLoop:
    """The loop of :func:`transition` with the servo model, with its two step inputs (the
    commanded position r, an external force f on the tool) and outputs (position, contact
    force) at ``substeps`` points per update, as :mod:`impedtool.analysis.response` takes it:
    r offsets the desired position (x_d = r + p) and the stiffness's error (X = x - r); f adds
    to the measured wrench and pushes the tool."""
    from dataclasses import replace

    from impedtool.analysis.response import _held_loop, _plant_hold, _Rows
    from impedtool.analysis.stability.sampled import plant_outputs, split_delay

    dt = 1.0 / rate
    alpha = filter_coefficient
    m, d, k, jd = gains.mass, gains.damping, gains.stiffness, gains.joint_damping
    loop = replace(servo, controller=replace(servo.controller, architecture="position-based"))
    A, _, outs = plant_outputs(loop)
    km = loop.arm.stiffness
    whole, frac = split_delay(loop.arm.delay, dt)
    plant = _plant_hold(loop, dt, frac, substeps)
    n = A.shape[0]
    hist = whole + 1
    size = n + 3 + hist
    rows = _Rows(size, n)
    unit, plant_row = rows.unit, rows.plant
    FF, V, P, H0, R, F = n, n + 1, n + 2, n + 3, size, size + 1
    cx, _ = outs["position"]
    cs, ds = outs["sensed"]
    w_old = km * unit(H0 + whole) + unit(F)
    measured = -(plant_row(cs) + ds * w_old) + unit(F)
    ff = alpha * measured + (1.0 - alpha) * unit(FF)
    acc = (ff - d * unit(V) - k * (plant_row(cx) - unit(R))) / m - jd * unit(V)
    v = unit(V) + dt * acc
    p = unit(P) + dt * v
    desired = unit(R) + p
    newest = desired if whole == 0 else unit(H0 + whole - 1)
    w_new = km * newest + unit(F)
    updated = {FF: ff, V: v, P: p, H0: desired,
               **{H0 + i: unit(H0 + i - 1) for i in range(1, hist)}}
    return _held_loop(plant, outs, rows, w_old, w_new, updated, dt, description)

"""The integration loop of :func:`impedtool.analysis.insertion.simulate`, on arrays and floats only.

:func:`_kernel` is the reference. It runs as a C port built at install
(``impedtool/_insertion_c.c``, held to this function by a test), else compiled by numba
where numba is installed, else as Python. The model and its documentation are in
:mod:`impedtool.analysis.insertion`.

Contacts are numbered by key: corner c of the peg on boundary segment s is c * nseg + s, and
the solid's corner k on the peg's edges is 4 * nseg + k. A contact's bristle (its elastic
friction state) lives in ``bristle[key]`` while the contact persists, and is reset when it
ends.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from impedtool.core.arrays import FloatArray

MAX_ATTEMPTS = 3
"""Solves a step may take while contacts switch from sticking to sliding."""


def _kernel(segs: FloatArray, env_corners: FloatArray, geometry: FloatArray,
            dynamics: FloatArray, reference: FloatArray, loop: FloatArray,
            initial: FloatArray, steps: int, record_every: int,
            delay_steps: int) -> tuple[FloatArray, float, FloatArray]:
    """Integrate; returns the record rows (t, l, d, theta, reference l and d, contact forces
    l and d, interface forces l and d, interface moment, contacts, energy dissipated), the
    energy dissipated and the final velocities.

    ``geometry``: w, length, kc, cc, mu, kt, ct, dt, h (compliance offset).
    ``dynamics``: masses (l, d), springs (l, d), dampers (l, d), rotational mass, rotational
    k and b, applied force (l, d) and moment.
    ``reference``: lateral offset, start depth, speed, final depth, time the ramp ends, tilt.
    ``loop``: 1 for the position-based loop; the filters' B and K (l, d).
    ``initial``: l, d, theta, vl, vd, omega.
    """
    w, length, kc, cc, mu, kt, ct, dt, h = (geometry[0], geometry[1], geometry[2], geometry[3],
                                           geometry[4], geometry[5], geometry[6], geometry[7],
                                           geometry[8])
    m0, m1, k0, k1, b0, b1 = dynamics[0], dynamics[1], dynamics[2], dynamics[3], dynamics[4], \
        dynamics[5]
    m_rot, rot_k, rot_b = dynamics[6], dynamics[7], dynamics[8]
    app0, app1, app2 = dynamics[9], dynamics[10], dynamics[11]
    ref_l, ref_d0, ref_speed, ref_final, ref_t_end, ref_tilt = (
        reference[0], reference[1], reference[2], reference[3], reference[4], reference[5])
    has_loop = loop[0] > 0.5
    filt_b0, filt_k0, filt_b1, filt_k1 = loop[1], loop[2], loop[3], loop[4]
    nseg = segs.shape[0]
    ncorner = env_corners.shape[0]
    nkeys = 4 * nseg + ncorner
    bristle = np.zeros(nkeys)
    active = np.zeros(nkeys, dtype=np.bool_)
    seen = np.zeros(nkeys, dtype=np.bool_)
    # Per contact of the current step: key, delta, normal (l, d), lever (l, d), and the
    # generalised normal and tangent directions.
    c_key = np.zeros(nkeys, dtype=np.int64)
    c_delta = np.zeros(nkeys)
    c_gn = np.zeros((nkeys, 3))
    c_gt = np.zeros((nkeys, 3))
    c_n = np.zeros((nkeys, 2))
    slip = np.zeros(nkeys)
    slipping = np.zeros(nkeys, dtype=np.bool_)
    history = np.zeros((delay_steps + 1, 2))
    head = 0
    filt0 = 0.0
    filt1 = 0.0
    n_rec = steps // record_every + 1
    rec = np.zeros((n_rec, 13))
    dissipated = 0.0
    ri = 0
    l, d, th = initial[0], initial[1], initial[2]
    vl, vd, om = initial[3], initial[4], initial[5]
    a = np.zeros((3, 3))
    rhs = np.zeros(3)
    corner_bl = np.array([w / 2, -w / 2, w / 2, -w / 2])
    corner_bd = np.array([0.0, 0.0, -length, -length])
    for step in range(steps + 1):
        t = step * dt
        if t < ref_t_end:
            lr, dr, vdr, thr = ref_l, ref_d0 + ref_speed * t, ref_speed, ref_tilt
        else:
            lr, dr, vdr, thr = ref_l, ref_final, 0.0, ref_tilt
        if has_loop:
            sensed0, sensed1 = history[head, 0], history[head, 1]
            den = filt_b0 + dt * filt_k0
            filt0 = (filt_b0 * filt0 + dt * sensed0) / den if den > 0 else 0.0
            den = filt_b1 + dt * filt_k1
            filt1 = (filt_b1 * filt1 + dt * sensed1) / den if den > 0 else 0.0
            lr, dr, vdr = lr - filt0, dr - filt1, 0.0
        # Contact detection at the current pose.
        c_th, s_th = math.cos(th), math.sin(th)
        nc = 0
        for ci in range(4):
            bl, bd = corner_bl[ci], corner_bd[ci]
            pl = l + c_th * bl - s_th * bd
            pd = d + s_th * bl + c_th * bd
            for si in range(nseg):
                al, ad, sl, sd, nl, nd = (segs[si, 0], segs[si, 1], segs[si, 2], segs[si, 3],
                                          segs[si, 4], segs[si, 5])
                el, ed = sl - al, sd - ad
                u = ((pl - al) * el + (pd - ad) * ed) / (el * el + ed * ed)
                if u < 0.0 or u > 1.0:
                    continue
                delta = -((pl - al) * nl + (pd - ad) * nd)
                if 0.0 < delta <= 0.25 * w:
                    rl, rd = pl - l, pd - d
                    c_key[nc] = ci * nseg + si
                    c_delta[nc] = delta
                    c_n[nc, 0], c_n[nc, 1] = nl, nd
                    c_gn[nc, 0], c_gn[nc, 1], c_gn[nc, 2] = nl, nd, -rd * nl + rl * nd
                    c_gt[nc, 0], c_gt[nc, 1], c_gt[nc, 2] = -nd, nl, rd * nd + rl * nl
                    nc += 1
        for ki in range(ncorner):
            rl, rd = env_corners[ki, 0] - l, env_corners[ki, 1] - d
            bl_ = c_th * rl + s_th * rd
            bd_ = -s_th * rl + c_th * rd
            if not (-length < bd_ < 0.0 and -w / 2 < bl_ < w / 2):
                continue
            # The smallest of the three depths (right edge, left edge, tip), first on ties.
            delta, nbl, nbd = w / 2 - bl_, 1.0, 0.0
            if bl_ + w / 2 < delta:
                delta, nbl, nbd = bl_ + w / 2, -1.0, 0.0
            if -bd_ < delta:
                delta, nbl, nbd = -bd_, 0.0, 1.0
            if delta <= 0.25 * w:
                nl = -(c_th * nbl - s_th * nbd)
                nd = -(s_th * nbl + c_th * nbd)
                c_key[nc] = 4 * nseg + ki
                c_delta[nc] = delta
                c_n[nc, 0], c_n[nc, 1] = nl, nd
                c_gn[nc, 0], c_gn[nc, 1], c_gn[nc, 2] = nl, nd, -rd * nl + rl * nd
                c_gt[nc, 0], c_gt[nc, 1], c_gt[nc, 2] = -nd, nl, rd * nd + rl * nl
                nc += 1
        # The impedance holds the compliance point c = tip + R(theta) (0, -h).
        cl, cd = l + h * s_th, d - h * c_th
        c_th_r, s_th_r = math.cos(thr), math.sin(thr)
        clr, cdr = lr + h * s_th_r, dr - h * c_th_r
        g00, g01, g02 = 1.0, 0.0, h * c_th
        g10, g11, g12 = 0.0, 1.0, h * s_th
        e0, e1 = cl - clr, cd - cdr
        for i in range(nc):
            slipping[i] = False
        v0 = v1 = v2 = 0.0
        for _attempt in range(MAX_ATTEMPTS):
            a[:, :] = 0.0
            a[0, 0], a[1, 1] = m0, m1
            a[2, 2] = m_rot + dt * rot_b + dt * dt * rot_k
            rhs[0] = m0 * vl + dt * app0
            rhs[1] = m1 * vd + dt * app1
            rhs[2] = m_rot * om + dt * (app2 - rot_k * (th - thr))
            # Lateral row (rate 0), then the insertion row (rate vdr).
            gain = dt * (k0 * dt + b0)
            f = dt * (-k0 * e0)
            rhs[0] += f * g00
            rhs[1] += f * g01
            rhs[2] += f * g02
            a[0, 0] += gain * g00 * g00
            a[0, 2] += gain * g00 * g02
            a[2, 0] += gain * g02 * g00
            a[2, 2] += gain * g02 * g02
            a[0, 1] += gain * g00 * g01
            a[1, 0] += gain * g01 * g00
            a[1, 1] += gain * g01 * g01
            a[1, 2] += gain * g01 * g02
            a[2, 1] += gain * g02 * g01
            gain = dt * (k1 * dt + b1)
            f = dt * (-k1 * e1 + b1 * vdr)
            rhs[0] += f * g10
            rhs[1] += f * g11
            rhs[2] += f * g12
            for i in range(3):
                gi = g10 if i == 0 else (g11 if i == 1 else g12)
                for j in range(3):
                    gj = g10 if j == 0 else (g11 if j == 1 else g12)
                    a[i, j] += gain * gi * gj
            kn = dt * (kc * dt + cc)
            ks = dt * (kt * dt + ct)
            for c in range(nc):
                for i in range(3):
                    rhs[i] += dt * kc * c_delta[c] * c_gn[c, i]
                    for j in range(3):
                        a[i, j] += kn * c_gn[c, i] * c_gn[c, j]
                if slipping[c]:
                    for i in range(3):
                        rhs[i] += dt * slip[c] * c_gt[c, i]
                else:
                    xi = bristle[c_key[c]] if active[c_key[c]] else 0.0
                    for i in range(3):
                        rhs[i] += -dt * kt * xi * c_gt[c, i]
                        for j in range(3):
                            a[i, j] += ks * c_gt[c, i] * c_gt[c, j]
            # Cramer's rule, as insertion._solve3.
            a00, a01, a02 = a[0, 0], a[0, 1], a[0, 2]
            a10, a11, a12 = a[1, 0], a[1, 1], a[1, 2]
            a20, a21, a22 = a[2, 0], a[2, 1], a[2, 2]
            r0, r1, r2 = rhs[0], rhs[1], rhs[2]
            q0 = a11 * a22 - a12 * a21
            q1 = a10 * a22 - a12 * a20
            q2 = a10 * a21 - a11 * a20
            det = a00 * q0 - a01 * q1 + a02 * q2
            v0 = (r0 * q0 - a01 * (r1 * a22 - a12 * r2) + a02 * (r1 * a21 - a11 * r2)) / det
            v1 = (a00 * (r1 * a22 - a12 * r2) - r0 * q1 + a02 * (a10 * r2 - r1 * a20)) / det
            v2 = (a00 * (a11 * r2 - r1 * a21) - a01 * (a10 * r2 - r1 * a20) + r0 * q2) / det
            changed = False
            for c in range(nc):
                if slipping[c]:
                    continue
                vn = c_gn[c, 0] * v0 + c_gn[c, 1] * v1 + c_gn[c, 2] * v2
                vt = c_gt[c, 0] * v0 + c_gt[c, 1] * v1 + c_gt[c, 2] * v2
                fn = max(kc * (c_delta[c] - dt * vn) - cc * vn, 0.0)
                xi = bristle[c_key[c]] if active[c_key[c]] else 0.0
                ft = -kt * (xi + dt * vt) - ct * vt
                if abs(ft) > mu * fn:
                    slipping[c] = True
                    slip[c] = math.copysign(mu * fn, ft)
                    changed = True
            if not changed:
                break
        # Contact forces actually applied, bristle updates and the energy they dissipated.
        fl = fd = 0.0
        for c in range(nc):
            key = c_key[c]
            vn = c_gn[c, 0] * v0 + c_gn[c, 1] * v1 + c_gn[c, 2] * v2
            vt = c_gt[c, 0] * v0 + c_gt[c, 1] * v1 + c_gt[c, 2] * v2
            fn = kc * (c_delta[c] - dt * vn) - cc * vn
            if slipping[c]:
                ft = slip[c]
                bristle[key] = -ft / kt
                dissipated += abs(ft * vt) * dt
            else:
                xi = (bristle[key] if active[key] else 0.0) + dt * vt
                ft = -kt * xi - ct * vt
                bristle[key] = xi
                dissipated += ct * vt * vt * dt
            active[key] = True
            seen[key] = True
            dissipated += cc * vn * vn * dt
            fl += fn * c_n[c, 0] - ft * c_n[c, 1]
            fd += fn * c_n[c, 1] + ft * c_n[c, 0]
        for key in range(nkeys):
            if active[key] and not seen[key]:
                active[key] = False
                bristle[key] = 0.0
            seen[key] = False
        if has_loop:
            # The force sensor reads what the peg pushes on the environment; the ring buffer
            # returns it delay_steps steps later.
            history[head, 0], history[head, 1] = -fl, -fd
            head = (head + 1) % (delay_steps + 1)
        cvl = g00 * v0 + g01 * v1 + g02 * v2
        cvd = g10 * v0 + g11 * v1 + g12 * v2
        fil = -k0 * (e0 + dt * cvl) - b0 * cvl
        fid = -k1 * (e1 + dt * cvd) - b1 * (cvd - vdr)
        mi = -rot_k * (th + dt * v2 - thr) - rot_b * v2
        if step % record_every == 0 and ri < n_rec:
            if t < ref_t_end:
                rl0, rd0 = ref_l, ref_d0 + ref_speed * t
            else:
                rl0, rd0 = ref_l, ref_final
            rec[ri, 0], rec[ri, 1], rec[ri, 2], rec[ri, 3] = t, l, d, th
            rec[ri, 4], rec[ri, 5], rec[ri, 6], rec[ri, 7] = rl0, rd0, fl, fd
            rec[ri, 8], rec[ri, 9], rec[ri, 10] = fil, fid, mi
            rec[ri, 11], rec[ri, 12] = nc, dissipated
            ri += 1
        l, d, th = l + dt * v0, d + dt * v1, th + dt * v2
        vl, vd, om = v0, v1, v2
    final = np.array([vl, vd, om])
    return rec[:ri], dissipated, final


def _c_integrate(segs: FloatArray, env_corners: FloatArray, geometry: FloatArray,
                 dynamics: FloatArray, reference: FloatArray, loop: FloatArray,
                 initial: FloatArray, steps: int, record_every: int,
                 delay_steps: int) -> tuple[FloatArray, float, FloatArray]:
    """:func:`_kernel` run by the C port (``impedtool/_insertion_c.c``), same arguments and
    results."""
    def c_array(values: FloatArray) -> FloatArray:
        return np.ascontiguousarray(values, dtype=np.float64)

    buffer, rows, dissipated, final = _C_PORT.integrate(
        c_array(segs), c_array(env_corners), c_array(geometry), c_array(dynamics),
        c_array(reference), c_array(loop), c_array(initial), int(steps), int(record_every),
        int(delay_steps))
    rec = np.frombuffer(buffer, dtype=np.float64).reshape(-1, 13)[:rows]
    return rec, float(dissipated), np.array(final)


def _c_port() -> Any:
    """The C port's module, or None where it was not built."""
    import importlib

    try:
        return importlib.import_module("impedtool._insertion_c")
    except ImportError:
        return None


_C_PORT = _c_port()


def _backend() -> tuple[Callable[..., tuple[FloatArray, float, FloatArray]], str]:
    """The fastest runner of :func:`_kernel` this installation has: the C port built at
    install, else numba (its compiled code cached on disk), else the function as Python."""
    if _C_PORT is not None:
        return _c_integrate, "c"
    try:
        import numba
    except ImportError:
        return _kernel, "python"
    return numba.njit(cache=True, nogil=True)(_kernel), "numba"


integrate, BACKEND = _backend()
"""The integration kernel, and what runs it: ``"c"``, ``"numba"`` or ``"python"`` (about 500
times slower than either: 12.4 s against 23 ms for experiment 1)."""

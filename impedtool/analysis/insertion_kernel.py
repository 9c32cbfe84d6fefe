# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""The integration loop of :func:`impedtool.analysis.insertion.simulate`, on arrays and floats.

One source text, two ways to run it. This file is valid Python and is the reference; at install
Cython compiles the same file (its pure-Python mode: the annotations below are C types to
Cython and plain annotations to Python), and where the compiled module is there it is imported
instead. :data:`COMPILED` says which runs; `simulate` notes when it is the interpreter (about
500 times slower, with the same results) and `impedtool --version` says so too.
:func:`reference` loads this file as Python whatever is installed, for the tests that hold the
compiled loop to it. The model and its documentation are in :mod:`impedtool.analysis.insertion`.

Contacts are numbered by key: corner c of the peg on boundary segment s is c * nseg + s, and
the solid's corner k on the peg's edges is 4 * nseg + k. A contact's bristle (its elastic
friction state) lives in ``bristle[key]`` while the contact persists, and is reset when it
ends.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import TYPE_CHECKING

import cython
import numpy as np

if TYPE_CHECKING:
    from impedtool.core.arrays import FloatArray

MAX_ATTEMPTS = 3
"""Solves a step may take while contacts switch from sticking to sliding."""

COMPILED: bool = cython.compiled
"""True where this module is the compiled extension, False where Python runs this file."""
NOT_COMPILED = ("the step loop was not compiled at install (no C compiler was found), so it "
                "runs as Python, about 500 times slower with the same results; install a C "
                "compiler and reinstall impedtool to compile it")
"""What a user is told where :data:`COMPILED` is False."""


def integrate(segs_in: FloatArray, env_corners_in: FloatArray, geometry_in: FloatArray,
              dynamics_in: FloatArray, reference_in: FloatArray, loop_in: FloatArray,
              initial_in: FloatArray, steps: cython.Py_ssize_t, record_every: cython.Py_ssize_t,
              delay_steps: cython.Py_ssize_t) -> tuple[FloatArray, float, FloatArray]:
    """Integrate; returns the record rows (t, l, d, theta, reference l and d, contact forces
    l and d, the wrist's force l and d and moment, contacts, energy dissipated), the
    energy dissipated and the final velocities.

    ``geometry``: w, length, kc, cc, mu, kt, ct, dt, h (compliance offset).
    ``dynamics``: masses (l, d), springs (l, d), dampers (l, d), rotational mass, rotational
    k and b, applied force (l, d) and moment, the peg's own mass and rotational inertia (what
    the wrist's reading carries of the peg's motion).
    ``reference``: lateral offset, start depth, speed, final depth, time the ramp ends, tilt.
    ``loop``: the controller: 0 the ideal impedance, 1 the position-based loop (the arm's
    position servo commanded by the reference less the impedance filter's output driven by the
    sensed force), 2 the torque-based loop (a force on the arm's body from the sampled position
    and velocity); the impedance's B and K (l, d); the controller's sample period in steps (the
    command is computed every that many steps and held between); 1 for Tustin's filter
    (position-based), 0 for the backward difference.
    ``initial``: l, d, theta, vl, vd, omega.
    """
    segs: cython.double[:, ::1] = np.ascontiguousarray(segs_in, dtype=np.float64)
    env_corners: cython.double[:, ::1] = np.ascontiguousarray(env_corners_in, dtype=np.float64)
    geometry: cython.double[::1] = np.ascontiguousarray(geometry_in, dtype=np.float64)
    dynamics: cython.double[::1] = np.ascontiguousarray(dynamics_in, dtype=np.float64)
    reference: cython.double[::1] = np.ascontiguousarray(reference_in, dtype=np.float64)
    loop: cython.double[::1] = np.ascontiguousarray(loop_in, dtype=np.float64)
    initial: cython.double[::1] = np.ascontiguousarray(initial_in, dtype=np.float64)
    w: cython.double = geometry[0]
    length: cython.double = geometry[1]
    kc: cython.double = geometry[2]
    cc: cython.double = geometry[3]
    mu: cython.double = geometry[4]
    kt: cython.double = geometry[5]
    ct: cython.double = geometry[6]
    dt: cython.double = geometry[7]
    h: cython.double = geometry[8]
    m0: cython.double = dynamics[0]
    m1: cython.double = dynamics[1]
    k0: cython.double = dynamics[2]
    k1: cython.double = dynamics[3]
    b0: cython.double = dynamics[4]
    b1: cython.double = dynamics[5]
    m_rot: cython.double = dynamics[6]
    rot_k: cython.double = dynamics[7]
    rot_b: cython.double = dynamics[8]
    app0: cython.double = dynamics[9]
    app1: cython.double = dynamics[10]
    app2: cython.double = dynamics[11]
    peg_m: cython.double = dynamics[12]
    peg_i: cython.double = dynamics[13]
    ref_l: cython.double = reference[0]
    ref_d0: cython.double = reference[1]
    ref_speed: cython.double = reference[2]
    ref_final: cython.double = reference[3]
    ref_t_end: cython.double = reference[4]
    ref_tilt: cython.double = reference[5]
    has_loop: cython.bint = loop[0] > 0.5
    torque_loop: cython.bint = loop[0] > 1.5
    sample_steps: cython.Py_ssize_t = max(int(loop[5]), 1)
    tustin: cython.bint = loop[6] > 0.5
    period: cython.double = sample_steps * dt
    filt_b0: cython.double = loop[1]
    filt_k0: cython.double = loop[2]
    filt_b1: cython.double = loop[3]
    filt_k1: cython.double = loop[4]
    nseg: cython.Py_ssize_t = segs.shape[0]
    ncorner: cython.Py_ssize_t = env_corners.shape[0]
    nkeys: cython.Py_ssize_t = 4 * nseg + ncorner
    bristle: cython.double[::1] = np.zeros(nkeys)
    active: cython.uchar[::1] = np.zeros(nkeys, dtype=np.uint8)
    seen: cython.uchar[::1] = np.zeros(nkeys, dtype=np.uint8)
    # Per contact of the current step: key, delta, normal (l, d), and the generalised normal
    # and tangent directions.
    c_key: cython.Py_ssize_t[::1] = np.zeros(nkeys, dtype=np.intp)
    c_delta: cython.double[::1] = np.zeros(nkeys)
    c_gn: cython.double[:, ::1] = np.zeros((nkeys, 3))
    c_gt: cython.double[:, ::1] = np.zeros((nkeys, 3))
    c_n: cython.double[:, ::1] = np.zeros((nkeys, 2))
    slip: cython.double[::1] = np.zeros(nkeys)
    slipping: cython.uchar[::1] = np.zeros(nkeys, dtype=np.uint8)
    # What the controller reads, delay_steps steps late: the sensed force (l, d), and the
    # compliance point's position (l, d) and velocity (l, d).
    history: cython.double[:, ::1] = np.zeros((delay_steps + 1, 6))
    head: cython.Py_ssize_t = 0
    filt0: cython.double = 0.0
    filt1: cython.double = 0.0
    last0: cython.double = 0.0
    last1: cython.double = 0.0
    cmd_l: cython.double = 0.0
    cmd_d: cython.double = 0.0
    push0: cython.double = 0.0
    push1: cython.double = 0.0
    i: cython.Py_ssize_t
    for i in range(delay_steps + 1):
        # Before the first reading arrives the sensors read the start: at rest, no force.
        history[i, 2] = initial[0] + geometry[8] * math.sin(initial[2])
        history[i, 3] = initial[1] - geometry[8] * math.cos(initial[2])
    n_rec: cython.Py_ssize_t = steps // record_every + 1
    rec_array = np.zeros((n_rec, 13))
    rec: cython.double[:, ::1] = rec_array
    dissipated: cython.double = 0.0
    ri: cython.Py_ssize_t = 0
    l: cython.double = initial[0]
    d: cython.double = initial[1]
    th: cython.double = initial[2]
    vl: cython.double = initial[3]
    vd: cython.double = initial[4]
    om: cython.double = initial[5]
    a: cython.double[:, ::1] = np.zeros((3, 3))
    rhs: cython.double[::1] = np.zeros(3)
    corner_bl: cython.double[::1] = np.array([w / 2, -w / 2, w / 2, -w / 2])
    corner_bd: cython.double[::1] = np.array([0.0, 0.0, -length, -length])
    step: cython.Py_ssize_t
    ci: cython.Py_ssize_t
    si: cython.Py_ssize_t
    ki: cython.Py_ssize_t
    nc: cython.Py_ssize_t
    c: cython.Py_ssize_t
    j: cython.Py_ssize_t
    key: cython.Py_ssize_t
    _attempt: cython.Py_ssize_t
    t: cython.double
    lr: cython.double
    dr: cython.double
    vdr: cython.double
    thr: cython.double
    sensed0: cython.double
    sensed1: cython.double
    den: cython.double
    c_th: cython.double
    s_th: cython.double
    bl: cython.double
    bd: cython.double
    pl: cython.double
    pd: cython.double
    al: cython.double
    ad: cython.double
    sl: cython.double
    sd: cython.double
    nl: cython.double
    nd: cython.double
    el: cython.double
    ed: cython.double
    u: cython.double
    delta: cython.double
    rl: cython.double
    rd: cython.double
    bl_: cython.double
    bd_: cython.double
    nbl: cython.double
    nbd: cython.double
    cl: cython.double
    cd: cython.double
    c_th_r: cython.double
    s_th_r: cython.double
    clr: cython.double
    cdr: cython.double
    g00: cython.double
    g01: cython.double
    g02: cython.double
    g10: cython.double
    g11: cython.double
    g12: cython.double
    e0: cython.double
    e1: cython.double
    v0: cython.double
    v1: cython.double
    v2: cython.double
    gain: cython.double
    f: cython.double
    gi: cython.double
    gj: cython.double
    kn: cython.double
    ks: cython.double
    xi: cython.double
    a00: cython.double
    a01: cython.double
    a02: cython.double
    a10: cython.double
    a11: cython.double
    a12: cython.double
    a20: cython.double
    a21: cython.double
    a22: cython.double
    r0: cython.double
    r1: cython.double
    r2: cython.double
    q0: cython.double
    q1: cython.double
    q2: cython.double
    det: cython.double
    changed: cython.bint
    vn: cython.double
    vt: cython.double
    fn: cython.double
    ft: cython.double
    fl: cython.double
    fd: cython.double
    cvl: cython.double
    cvd: cython.double
    mc: cython.double
    wl: cython.double
    wd: cython.double
    wm: cython.double
    rl0: cython.double
    rd0: cython.double
    ce0: cython.double
    ce1: cython.double
    for step in range(steps + 1):
        t = step * dt
        if t < ref_t_end:
            lr = ref_l
            dr = ref_d0 + ref_speed * t
            vdr = ref_speed
            thr = ref_tilt
        else:
            lr = ref_l
            dr = ref_final
            vdr = 0.0
            thr = ref_tilt
        if has_loop and step % sample_steps == 0:
            # A sample of the digital controller: read what the sensors gave delay_steps steps
            # ago, compute the command, and hold it until the next sample.
            sensed0 = history[head, 0]
            sensed1 = history[head, 1]
            if torque_loop:
                c_th_r = math.cos(thr)
                s_th_r = math.sin(thr)
                ce0 = history[head, 2] - (lr + h * s_th_r)
                ce1 = history[head, 3] - (dr - h * c_th_r)
                push0 = -filt_k0 * ce0 - filt_b0 * history[head, 4]
                push1 = -filt_k1 * ce1 - filt_b1 * (history[head, 5] - vdr)
            else:
                if tustin:
                    den = 2.0 * filt_b0 / period + filt_k0
                    filt0 = (((2.0 * filt_b0 / period - filt_k0) * filt0 + sensed0 + last0) / den
                             if den > 0 else 0.0)
                    den = 2.0 * filt_b1 / period + filt_k1
                    filt1 = (((2.0 * filt_b1 / period - filt_k1) * filt1 + sensed1 + last1) / den
                             if den > 0 else 0.0)
                else:
                    den = filt_b0 + period * filt_k0
                    filt0 = (filt_b0 * filt0 + period * sensed0) / den if den > 0 else 0.0
                    den = filt_b1 + period * filt_k1
                    filt1 = (filt_b1 * filt1 + period * sensed1) / den if den > 0 else 0.0
                last0 = sensed0
                last1 = sensed1
                cmd_l = lr - filt0
                cmd_d = dr - filt1
        if has_loop and not torque_loop:
            lr = cmd_l
            dr = cmd_d
            vdr = 0.0
        if torque_loop:
            # The arm's body: its own damping to the ground (no servo spring), driven by the
            # held command force.
            vdr = 0.0
        # Contact detection at the current pose.
        c_th = math.cos(th)
        s_th = math.sin(th)
        nc = 0
        for ci in range(4):
            bl = corner_bl[ci]
            bd = corner_bd[ci]
            pl = l + c_th * bl - s_th * bd
            pd = d + s_th * bl + c_th * bd
            for si in range(nseg):
                al = segs[si, 0]
                ad = segs[si, 1]
                sl = segs[si, 2]
                sd = segs[si, 3]
                nl = segs[si, 4]
                nd = segs[si, 5]
                el = sl - al
                ed = sd - ad
                u = ((pl - al) * el + (pd - ad) * ed) / (el * el + ed * ed)
                if u < 0.0 or u > 1.0:
                    continue
                delta = -((pl - al) * nl + (pd - ad) * nd)
                if 0.0 < delta <= 0.25 * w:
                    rl = pl - l
                    rd = pd - d
                    c_key[nc] = ci * nseg + si
                    c_delta[nc] = delta
                    c_n[nc, 0] = nl
                    c_n[nc, 1] = nd
                    c_gn[nc, 0] = nl
                    c_gn[nc, 1] = nd
                    c_gn[nc, 2] = -rd * nl + rl * nd
                    c_gt[nc, 0] = -nd
                    c_gt[nc, 1] = nl
                    c_gt[nc, 2] = rd * nd + rl * nl
                    nc += 1
        for ki in range(ncorner):
            rl = env_corners[ki, 0] - l
            rd = env_corners[ki, 1] - d
            bl_ = c_th * rl + s_th * rd
            bd_ = -s_th * rl + c_th * rd
            if not (-length < bd_ < 0.0 and -w / 2 < bl_ < w / 2):
                continue
            # The smallest of the three depths (right edge, left edge, tip), first on ties.
            delta = w / 2 - bl_
            nbl = 1.0
            nbd = 0.0
            if bl_ + w / 2 < delta:
                delta = bl_ + w / 2
                nbl = -1.0
                nbd = 0.0
            if -bd_ < delta:
                delta = -bd_
                nbl = 0.0
                nbd = 1.0
            if delta <= 0.25 * w:
                nl = -(c_th * nbl - s_th * nbd)
                nd = -(s_th * nbl + c_th * nbd)
                c_key[nc] = 4 * nseg + ki
                c_delta[nc] = delta
                c_n[nc, 0] = nl
                c_n[nc, 1] = nd
                c_gn[nc, 0] = nl
                c_gn[nc, 1] = nd
                c_gn[nc, 2] = -rd * nl + rl * nd
                c_gt[nc, 0] = -nd
                c_gt[nc, 1] = nl
                c_gt[nc, 2] = rd * nd + rl * nl
                nc += 1
        # The impedance holds the compliance point c = tip + R(theta) (0, -h).
        cl = l + h * s_th
        cd = d - h * c_th
        c_th_r = math.cos(thr)
        s_th_r = math.sin(thr)
        clr = lr + h * s_th_r
        cdr = dr - h * c_th_r
        g00 = 1.0
        g01 = 0.0
        g02 = h * c_th
        g10 = 0.0
        g11 = 1.0
        g12 = h * s_th
        e0 = cl - clr
        e1 = cd - cdr
        for i in range(nc):
            slipping[i] = False
        v0 = 0.0
        v1 = 0.0
        v2 = 0.0
        for _attempt in range(MAX_ATTEMPTS):
            for i in range(3):
                for j in range(3):
                    a[i, j] = 0.0
            a[0, 0] = m0
            a[1, 1] = m1
            a[2, 2] = m_rot + dt * rot_b + dt * dt * rot_k
            rhs[0] = m0 * vl + dt * (app0 + push0 * g00 + push1 * g10)
            rhs[1] = m1 * vd + dt * (app1 + push0 * g01 + push1 * g11)
            rhs[2] = m_rot * om + dt * (app2 + push0 * g02 + push1 * g12 - rot_k * (th - thr))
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
            a00 = a[0, 0]
            a01 = a[0, 1]
            a02 = a[0, 2]
            a10 = a[1, 0]
            a11 = a[1, 1]
            a12 = a[1, 2]
            a20 = a[2, 0]
            a21 = a[2, 1]
            a22 = a[2, 2]
            r0 = rhs[0]
            r1 = rhs[1]
            r2 = rhs[2]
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
        fl = 0.0
        fd = 0.0
        mc = 0.0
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
            mc += fn * c_gn[c, 2] + ft * c_gt[c, 2]
        for key in range(nkeys):
            if active[key] and not seen[key]:
                active[key] = False
                bristle[key] = 0.0
            seen[key] = False
        cvl = g00 * v0 + g01 * v1 + g02 * v2
        cvd = g10 * v0 + g11 * v1 + g12 * v2
        if has_loop:
            # The force sensor reads what the peg pushes on the environment, the joint sensors
            # the compliance point's new position and velocity; the ring buffer returns them
            # delay_steps steps later.
            history[head, 0] = -fl
            history[head, 1] = -fd
            history[head, 2] = cl + dt * cvl
            history[head, 3] = cd + dt * cvd
            history[head, 4] = cvl
            history[head, 5] = cvd
            head = (head + 1) % (delay_steps + 1)
        if step % record_every == 0 and ri < n_rec:
            if t < ref_t_end:
                rl0 = ref_l
                rd0 = ref_d0 + ref_speed * t
            else:
                rl0 = ref_l
                rd0 = ref_final
            rec[ri, 0] = t
            rec[ri, 1] = l
            rec[ri, 2] = d
            rec[ri, 3] = th
            rec[ri, 4] = rl0
            rec[ri, 5] = rd0
            rec[ri, 6] = fl
            rec[ri, 7] = fd
            # What a wrist sensor between the arm and the peg reads: the peg's own inertia
            # less the contact and applied loads on it (the peg's equation of motion), not the
            # impedance's or the servo's effort, which also moves the arm's own inertia.
            wl = peg_m * (v0 - vl) / dt - fl - app0
            wd = peg_m * (v1 - vd) / dt - fd - app1
            wm = peg_i * (v2 - om) / dt - mc - app2
            rec[ri, 8] = wl
            rec[ri, 9] = wd
            rec[ri, 10] = wm
            rec[ri, 11] = nc
            rec[ri, 12] = dissipated
            ri += 1
        l = l + dt * v0
        d = d + dt * v1
        th = th + dt * v2
        vl = v0
        vd = v1
        om = v2
    return rec_array[:ri], dissipated, np.array([vl, vd, om])


def reference() -> ModuleType:
    """This file run as Python (whether or not the compiled module is installed): the reference
    the compiled loop is held to."""
    import importlib.util
    from pathlib import Path

    source = Path(__file__).with_name("insertion_kernel.py")
    spec = importlib.util.spec_from_file_location("impedtool.analysis._insertion_reference",
                                                  source)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module

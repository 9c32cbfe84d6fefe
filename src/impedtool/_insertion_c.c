/* The insertion simulation's step loop in C: a line-by-line port of
 * impedtool.analysis.insertion_kernel._kernel, which stays the reference (a test holds this port to
 * it to 1e-12 on several tasks). Built at install as an optional extension: where it is
 * missing, _insertion_kernel runs the Python function (compiled by numba if installed).
 *
 * Why C and not only numba: numba's cached kernel costs 0.3 s to load and numba 0.2 s to
 * import in every process, which is most of a 55 s insertion's wall time; this loads in a
 * millisecond. Floating-point contraction is off (setup.py) and every expression keeps the
 * Python one's order, so the results are the same operations in the same order.
 *
 * integrate(segs, env_corners, geometry, dynamics, reference, loop, initial,
 *           steps, record_every, delay_steps) -> (bytearray rec, rows, dissipated,
 *           (vl, vd, omega))
 * Every array argument is a C-contiguous float64 buffer; rec holds rows x 13 float64.
 * Raises ZeroDivisionError where the Python function would (a singular step matrix).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define MAX_ATTEMPTS 3
#define NREC_COLS 13

typedef struct {
    Py_buffer view;
    int held;
} Buffer;

static int get_buffer(PyObject *obj, Buffer *buf, const char *name, int ndim, Py_ssize_t cols,
                      Py_ssize_t min_len) {
    buf->held = 0;
    if (PyObject_GetBuffer(obj, &buf->view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        return -1;
    }
    buf->held = 1;
    if (buf->view.itemsize != 8 || buf->view.format == NULL || strcmp(buf->view.format, "d") != 0
        || buf->view.ndim != ndim || (ndim == 2 && buf->view.shape[1] != cols)
        || buf->view.shape[0] < min_len) {
        PyErr_Format(PyExc_TypeError, "%s: expected a C-contiguous float64 array of %d "
                     "dimension(s)%s", name, ndim, ndim == 2 ? " with the stated columns" : "");
        return -1;
    }
    return 0;
}

static void release(Buffer *buf) {
    if (buf->held) {
        PyBuffer_Release(&buf->view);
        buf->held = 0;
    }
}

/* The state the loop allocates once. */
typedef struct {
    double *bristle, *c_delta, *c_gn, *c_gt, *c_n, *slip, *history;
    unsigned char *active, *seen, *slipping;
    long long *c_key;
} Work;

static void free_work(Work *w) {
    free(w->bristle); free(w->c_delta); free(w->c_gn); free(w->c_gt); free(w->c_n);
    free(w->slip); free(w->history); free(w->active); free(w->seen); free(w->slipping);
    free(w->c_key);
}

/* Returns 0, or 1 where a step's matrix is singular (det == 0). */
static int run(const double *segs, Py_ssize_t nseg, const double *env_corners,
               Py_ssize_t ncorner, const double *geometry, const double *dynamics,
               const double *reference, const double *loop, const double *initial,
               long long steps, long long record_every, long long delay_steps, Work *wk,
               double *rec, long long n_rec, long long *rows, double *dissipated_out,
               double *final) {
    const double w = geometry[0], length = geometry[1], kc = geometry[2], cc = geometry[3];
    const double mu = geometry[4], kt = geometry[5], ct = geometry[6], dt = geometry[7];
    const double h = geometry[8];
    const double m0 = dynamics[0], m1 = dynamics[1], k0 = dynamics[2], k1 = dynamics[3];
    const double b0 = dynamics[4], b1 = dynamics[5];
    const double m_rot = dynamics[6], rot_k = dynamics[7], rot_b = dynamics[8];
    const double app0 = dynamics[9], app1 = dynamics[10], app2 = dynamics[11];
    const double ref_l = reference[0], ref_d0 = reference[1], ref_speed = reference[2];
    const double ref_final = reference[3], ref_t_end = reference[4], ref_tilt = reference[5];
    const int has_loop = loop[0] > 0.5;
    const double filt_b0 = loop[1], filt_k0 = loop[2], filt_b1 = loop[3], filt_k1 = loop[4];
    const long long nkeys = 4 * (long long)nseg + ncorner;
    double *bristle = wk->bristle, *c_delta = wk->c_delta, *c_gn = wk->c_gn, *c_gt = wk->c_gt;
    double *c_n = wk->c_n, *slip = wk->slip, *history = wk->history;
    unsigned char *active = wk->active, *seen = wk->seen, *slipping = wk->slipping;
    long long *c_key = wk->c_key;
    long long head = 0, ri = 0;
    double filt0 = 0.0, filt1 = 0.0, dissipated = 0.0;
    double l = initial[0], d = initial[1], th = initial[2];
    double vl = initial[3], vd = initial[4], om = initial[5];
    double a[3][3], rhs[3];
    const double corner_bl[4] = {w / 2, -w / 2, w / 2, -w / 2};
    const double corner_bd[4] = {0.0, 0.0, -length, -length};

    for (long long step = 0; step <= steps; step++) {
        const double t = step * dt;
        double lr, dr, vdr, thr;
        if (t < ref_t_end) {
            lr = ref_l; dr = ref_d0 + ref_speed * t; vdr = ref_speed; thr = ref_tilt;
        } else {
            lr = ref_l; dr = ref_final; vdr = 0.0; thr = ref_tilt;
        }
        if (has_loop) {
            const double sensed0 = history[2 * head], sensed1 = history[2 * head + 1];
            double den = filt_b0 + dt * filt_k0;
            filt0 = den > 0 ? (filt_b0 * filt0 + dt * sensed0) / den : 0.0;
            den = filt_b1 + dt * filt_k1;
            filt1 = den > 0 ? (filt_b1 * filt1 + dt * sensed1) / den : 0.0;
            lr = lr - filt0; dr = dr - filt1; vdr = 0.0;
        }
        /* Contact detection at the current pose. */
        const double c_th = cos(th), s_th = sin(th);
        long long nc = 0;
        for (int ci = 0; ci < 4; ci++) {
            const double bl = corner_bl[ci], bd = corner_bd[ci];
            const double pl = l + c_th * bl - s_th * bd;
            const double pd = d + s_th * bl + c_th * bd;
            for (Py_ssize_t si = 0; si < nseg; si++) {
                const double *sg = segs + 6 * si;
                const double al = sg[0], ad = sg[1], sl = sg[2], sd = sg[3], nl = sg[4];
                const double nd = sg[5];
                const double el = sl - al, ed = sd - ad;
                const double u = ((pl - al) * el + (pd - ad) * ed) / (el * el + ed * ed);
                if (u < 0.0 || u > 1.0) {
                    continue;
                }
                const double delta = -((pl - al) * nl + (pd - ad) * nd);
                if (0.0 < delta && delta <= 0.25 * w) {
                    const double rl = pl - l, rd = pd - d;
                    c_key[nc] = ci * (long long)nseg + si;
                    c_delta[nc] = delta;
                    c_n[2 * nc] = nl; c_n[2 * nc + 1] = nd;
                    c_gn[3 * nc] = nl; c_gn[3 * nc + 1] = nd; c_gn[3 * nc + 2] = -rd * nl + rl * nd;
                    c_gt[3 * nc] = -nd; c_gt[3 * nc + 1] = nl; c_gt[3 * nc + 2] = rd * nd + rl * nl;
                    nc++;
                }
            }
        }
        for (Py_ssize_t ki = 0; ki < ncorner; ki++) {
            const double rl = env_corners[2 * ki] - l, rd = env_corners[2 * ki + 1] - d;
            const double bl_ = c_th * rl + s_th * rd;
            const double bd_ = -s_th * rl + c_th * rd;
            if (!(-length < bd_ && bd_ < 0.0 && -w / 2 < bl_ && bl_ < w / 2)) {
                continue;
            }
            /* The smallest of the three depths (right edge, left edge, tip), first on ties. */
            double delta = w / 2 - bl_, nbl = 1.0, nbd = 0.0;
            if (bl_ + w / 2 < delta) {
                delta = bl_ + w / 2; nbl = -1.0; nbd = 0.0;
            }
            if (-bd_ < delta) {
                delta = -bd_; nbl = 0.0; nbd = 1.0;
            }
            if (delta <= 0.25 * w) {
                const double nl = -(c_th * nbl - s_th * nbd);
                const double nd = -(s_th * nbl + c_th * nbd);
                c_key[nc] = 4 * (long long)nseg + ki;
                c_delta[nc] = delta;
                c_n[2 * nc] = nl; c_n[2 * nc + 1] = nd;
                c_gn[3 * nc] = nl; c_gn[3 * nc + 1] = nd; c_gn[3 * nc + 2] = -rd * nl + rl * nd;
                c_gt[3 * nc] = -nd; c_gt[3 * nc + 1] = nl; c_gt[3 * nc + 2] = rd * nd + rl * nl;
                nc++;
            }
        }
        /* The impedance holds the compliance point c = tip + R(theta) (0, -h). */
        const double cl = l + h * s_th, cd = d - h * c_th;
        const double c_th_r = cos(thr), s_th_r = sin(thr);
        const double clr = lr + h * s_th_r, cdr = dr - h * c_th_r;
        const double g00 = 1.0, g01 = 0.0, g02 = h * c_th;
        const double g10 = 0.0, g11 = 1.0, g12 = h * s_th;
        const double e0 = cl - clr, e1 = cd - cdr;
        const double g1[3] = {g10, g11, g12};
        for (long long i = 0; i < nc; i++) {
            slipping[i] = 0;
        }
        double v0 = 0.0, v1 = 0.0, v2 = 0.0;
        for (int attempt = 0; attempt < MAX_ATTEMPTS; attempt++) {
            memset(a, 0, sizeof a);
            a[0][0] = m0; a[1][1] = m1;
            a[2][2] = m_rot + dt * rot_b + dt * dt * rot_k;
            rhs[0] = m0 * vl + dt * app0;
            rhs[1] = m1 * vd + dt * app1;
            rhs[2] = m_rot * om + dt * (app2 - rot_k * (th - thr));
            /* Lateral row (rate 0), then the insertion row (rate vdr). */
            double gain = dt * (k0 * dt + b0);
            double f = dt * (-k0 * e0);
            rhs[0] += f * g00;
            rhs[1] += f * g01;
            rhs[2] += f * g02;
            a[0][0] += gain * g00 * g00;
            a[0][2] += gain * g00 * g02;
            a[2][0] += gain * g02 * g00;
            a[2][2] += gain * g02 * g02;
            a[0][1] += gain * g00 * g01;
            a[1][0] += gain * g01 * g00;
            a[1][1] += gain * g01 * g01;
            a[1][2] += gain * g01 * g02;
            a[2][1] += gain * g02 * g01;
            gain = dt * (k1 * dt + b1);
            f = dt * (-k1 * e1 + b1 * vdr);
            rhs[0] += f * g10;
            rhs[1] += f * g11;
            rhs[2] += f * g12;
            for (int i = 0; i < 3; i++) {
                for (int j = 0; j < 3; j++) {
                    a[i][j] += gain * g1[i] * g1[j];
                }
            }
            const double kn = dt * (kc * dt + cc);
            const double ks = dt * (kt * dt + ct);
            for (long long c = 0; c < nc; c++) {
                const double *gn = c_gn + 3 * c, *gt = c_gt + 3 * c;
                for (int i = 0; i < 3; i++) {
                    rhs[i] += dt * kc * c_delta[c] * gn[i];
                    for (int j = 0; j < 3; j++) {
                        a[i][j] += kn * gn[i] * gn[j];
                    }
                }
                if (slipping[c]) {
                    for (int i = 0; i < 3; i++) {
                        rhs[i] += dt * slip[c] * gt[i];
                    }
                } else {
                    const double xi = active[c_key[c]] ? bristle[c_key[c]] : 0.0;
                    for (int i = 0; i < 3; i++) {
                        rhs[i] += -dt * kt * xi * gt[i];
                        for (int j = 0; j < 3; j++) {
                            a[i][j] += ks * gt[i] * gt[j];
                        }
                    }
                }
            }
            /* Cramer's rule, as insertion._solve3. */
            const double a00 = a[0][0], a01 = a[0][1], a02 = a[0][2];
            const double a10 = a[1][0], a11 = a[1][1], a12 = a[1][2];
            const double a20 = a[2][0], a21 = a[2][1], a22 = a[2][2];
            const double r0 = rhs[0], r1 = rhs[1], r2 = rhs[2];
            const double q0 = a11 * a22 - a12 * a21;
            const double q1 = a10 * a22 - a12 * a20;
            const double q2 = a10 * a21 - a11 * a20;
            const double det = a00 * q0 - a01 * q1 + a02 * q2;
            if (det == 0.0) {
                return 1;
            }
            v0 = (r0 * q0 - a01 * (r1 * a22 - a12 * r2) + a02 * (r1 * a21 - a11 * r2)) / det;
            v1 = (a00 * (r1 * a22 - a12 * r2) - r0 * q1 + a02 * (a10 * r2 - r1 * a20)) / det;
            v2 = (a00 * (a11 * r2 - r1 * a21) - a01 * (a10 * r2 - r1 * a20) + r0 * q2) / det;
            int changed = 0;
            for (long long c = 0; c < nc; c++) {
                if (slipping[c]) {
                    continue;
                }
                const double *gn = c_gn + 3 * c, *gt = c_gt + 3 * c;
                const double vn = gn[0] * v0 + gn[1] * v1 + gn[2] * v2;
                const double vt = gt[0] * v0 + gt[1] * v1 + gt[2] * v2;
                /* Python's max(x, 0.0): x unless 0.0 is larger. */
                double fn = kc * (c_delta[c] - dt * vn) - cc * vn;
                if (0.0 > fn) {
                    fn = 0.0;
                }
                const double xi = active[c_key[c]] ? bristle[c_key[c]] : 0.0;
                const double ft = -kt * (xi + dt * vt) - ct * vt;
                if (fabs(ft) > mu * fn) {
                    slipping[c] = 1;
                    slip[c] = copysign(mu * fn, ft);
                    changed = 1;
                }
            }
            if (!changed) {
                break;
            }
        }
        /* Contact forces actually applied, bristle updates and the energy they dissipated. */
        double fl = 0.0, fd = 0.0;
        for (long long c = 0; c < nc; c++) {
            const long long key = c_key[c];
            const double *gn = c_gn + 3 * c, *gt = c_gt + 3 * c;
            const double vn = gn[0] * v0 + gn[1] * v1 + gn[2] * v2;
            const double vt = gt[0] * v0 + gt[1] * v1 + gt[2] * v2;
            const double fn = kc * (c_delta[c] - dt * vn) - cc * vn;
            double ft;
            if (slipping[c]) {
                ft = slip[c];
                bristle[key] = -ft / kt;
                dissipated += fabs(ft * vt) * dt;
            } else {
                const double xi = (active[key] ? bristle[key] : 0.0) + dt * vt;
                ft = -kt * xi - ct * vt;
                bristle[key] = xi;
                dissipated += ct * vt * vt * dt;
            }
            active[key] = 1;
            seen[key] = 1;
            dissipated += cc * vn * vn * dt;
            fl += fn * c_n[2 * c] - ft * c_n[2 * c + 1];
            fd += fn * c_n[2 * c + 1] + ft * c_n[2 * c];
        }
        for (long long key = 0; key < nkeys; key++) {
            if (active[key] && !seen[key]) {
                active[key] = 0;
                bristle[key] = 0.0;
            }
            seen[key] = 0;
        }
        if (has_loop) {
            /* The force sensor reads what the peg pushes on the environment; the ring buffer
             * returns it delay_steps steps later. */
            history[2 * head] = -fl; history[2 * head + 1] = -fd;
            head = (head + 1) % (delay_steps + 1);
        }
        const double cvl = g00 * v0 + g01 * v1 + g02 * v2;
        const double cvd = g10 * v0 + g11 * v1 + g12 * v2;
        const double fil = -k0 * (e0 + dt * cvl) - b0 * cvl;
        const double fid = -k1 * (e1 + dt * cvd) - b1 * (cvd - vdr);
        const double mi = -rot_k * (th + dt * v2 - thr) - rot_b * v2;
        if (step % record_every == 0 && ri < n_rec) {
            double rl0, rd0;
            if (t < ref_t_end) {
                rl0 = ref_l; rd0 = ref_d0 + ref_speed * t;
            } else {
                rl0 = ref_l; rd0 = ref_final;
            }
            double *row = rec + NREC_COLS * ri;
            row[0] = t; row[1] = l; row[2] = d; row[3] = th;
            row[4] = rl0; row[5] = rd0; row[6] = fl; row[7] = fd;
            row[8] = fil; row[9] = fid; row[10] = mi;
            row[11] = (double)nc; row[12] = dissipated;
            ri++;
        }
        l = l + dt * v0; d = d + dt * v1; th = th + dt * v2;
        vl = v0; vd = v1; om = v2;
    }
    *rows = ri;
    *dissipated_out = dissipated;
    final[0] = vl; final[1] = vd; final[2] = om;
    return 0;
}

static PyObject *integrate(PyObject *self, PyObject *args) {
    PyObject *objs[7];
    long long steps, record_every, delay_steps;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOOLLL", &objs[0], &objs[1], &objs[2], &objs[3], &objs[4],
                          &objs[5], &objs[6], &steps, &record_every, &delay_steps)) {
        return NULL;
    }
    if (steps < 0 || record_every < 1 || delay_steps < 0) {
        PyErr_SetString(PyExc_ValueError, "steps and delay_steps must be >= 0, record_every >= 1");
        return NULL;
    }
    static const char *names[7] = {"segs", "env_corners", "geometry", "dynamics", "reference",
                                   "loop", "initial"};
    static const int ndims[7] = {2, 2, 1, 1, 1, 1, 1};
    static const Py_ssize_t cols[7] = {6, 2, 0, 0, 0, 0, 0};
    static const Py_ssize_t lens[7] = {0, 0, 9, 12, 6, 5, 6};
    Buffer bufs[7];
    PyObject *result = NULL, *rec = NULL;
    Work wk;
    memset(&wk, 0, sizeof wk);
    memset(bufs, 0, sizeof bufs);
    for (int i = 0; i < 7; i++) {
        if (get_buffer(objs[i], &bufs[i], names[i], ndims[i], cols[i], lens[i]) < 0) {
            goto done;
        }
    }
    const Py_ssize_t nseg = bufs[0].view.shape[0], ncorner = bufs[1].view.shape[0];
    const long long nkeys = 4 * (long long)nseg + ncorner;
    const long long n_rec = steps / record_every + 1;
    if (n_rec > PY_SSIZE_T_MAX / (NREC_COLS * 8)) {
        PyErr_NoMemory();
        goto done;
    }
    rec = PyByteArray_FromStringAndSize(NULL, (Py_ssize_t)(n_rec * NREC_COLS * 8));
    if (rec == NULL) {
        goto done;
    }
    const size_t n = (size_t)(nkeys > 0 ? nkeys : 1);
    wk.bristle = calloc(n, sizeof(double));
    wk.c_delta = calloc(n, sizeof(double));
    wk.c_gn = calloc(3 * n, sizeof(double));
    wk.c_gt = calloc(3 * n, sizeof(double));
    wk.c_n = calloc(2 * n, sizeof(double));
    wk.slip = calloc(n, sizeof(double));
    wk.history = calloc(2 * (size_t)(delay_steps + 1), sizeof(double));
    wk.active = calloc(n, 1);
    wk.seen = calloc(n, 1);
    wk.slipping = calloc(n, 1);
    wk.c_key = calloc(n, sizeof(long long));
    if (!wk.bristle || !wk.c_delta || !wk.c_gn || !wk.c_gt || !wk.c_n || !wk.slip
        || !wk.history || !wk.active || !wk.seen || !wk.slipping || !wk.c_key) {
        PyErr_NoMemory();
        goto done;
    }
    long long rows = 0;
    double dissipated = 0.0, final[3] = {0.0, 0.0, 0.0};
    int singular;
    double *rec_data = (double *)PyByteArray_AS_STRING(rec);
    Py_BEGIN_ALLOW_THREADS
    singular = run((const double *)bufs[0].view.buf, nseg, (const double *)bufs[1].view.buf,
                   ncorner, (const double *)bufs[2].view.buf, (const double *)bufs[3].view.buf,
                   (const double *)bufs[4].view.buf, (const double *)bufs[5].view.buf,
                   (const double *)bufs[6].view.buf, steps, record_every, delay_steps, &wk,
                   rec_data, n_rec, &rows, &dissipated, final);
    Py_END_ALLOW_THREADS
    if (singular) {
        PyErr_SetString(PyExc_ZeroDivisionError, "float division by zero (a singular step)");
        goto done;
    }
    result = Py_BuildValue("OLd(ddd)", rec, rows, dissipated, final[0], final[1], final[2]);
done:
    Py_XDECREF(rec);
    free_work(&wk);
    for (int i = 0; i < 7; i++) {
        release(&bufs[i]);
    }
    return result;
}

static PyMethodDef methods[] = {
    {"integrate", integrate, METH_VARARGS,
     "The insertion step loop; see impedtool.analysis.insertion_kernel._kernel."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_insertion_c",
    "The insertion simulation's step loop in C (impedtool.analysis.insertion_kernel's reference port).",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__insertion_c(void) {
    return PyModule_Create(&module);
}

"""Rightmost roots of retarded quasi-polynomials by spectral discretisation.

The characteristic function f(s) = p_0(s) + sum_k p_k(s) exp(-s tau_k), with
deg p_k < deg p_0 = n (retarded type), is the characteristic function of the
companion-form delay equation x^(n)(t) = -sum_k sum_j c_kj x^(j)(t - tau_k). Its
infinitesimal generator is discretised by Chebyshev collocation on [-tau_max, 0]
(Breda, Maset & Vermiglio, SIAM J. Sci. Comput. 27, 2005); the eigenvalues of
the resulting matrix approximate the rightmost roots, which are then polished by
Newton's method on f itself.

Every root with Re s >= 0 lies in the disc |s| <= R of :func:`cauchy_radius`
(for Re s >= 0, |exp(-s tau)| <= 1), and the discretisation is sized so that
roots in that disc are resolved; a root count is therefore a count of the true
roots, not of the discretisation's.

References
----------
D. Breda, S. Maset, R. Vermiglio, "Pseudospectral differencing methods for
characteristic roots of delay differential equations", SIAM J. Sci. Comput.
27(2), 482-495, 2005.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from impedtool.analysis.stability.quasipoly import NumericQuasiPolynomial
from impedtool.core.arrays import FloatArray

ComplexArray = NDArray[Any]


def cauchy_radius(f: NumericQuasiPolynomial) -> float:
    """R such that f has no root with Re s >= 0 and |s| > R.

    For Re s >= 0: |f(s)| >= |a_n| r^n - sum_{j<n} (|a_j| + sum_k |p_kj|) r^j, which is
    positive beyond the single positive root of that polynomial in r = |s|.
    """
    n = f.degree
    lead = abs(f.terms[0.0][n])
    bound = np.zeros(n)
    for c in f.terms.values():
        m = min(len(c), n)
        bound[:m] += np.abs(c[:m])
    if not np.any(bound):
        return 0.0
    # Bisection on the monotone tail: g(r) = lead r^n - sum bound_j r^j.
    def g(r: float) -> float:
        return lead * r**n - float(np.dot(bound, r ** np.arange(n)))
    hi = 1.0
    while g(hi) <= 0:
        hi *= 2.0
    lo = 0.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if g(mid) > 0:
            hi = mid
        else:
            lo = mid
    return hi


def _cheb(n: int) -> tuple[FloatArray, FloatArray]:
    """Chebyshev points x_j = cos(j pi / n) and differentiation matrix (Trefethen, 2000)."""
    x = np.cos(np.pi * np.arange(n + 1) / n)
    c = np.ones(n + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(n + 1)
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(n + 1))
    d -= np.diag(d.sum(axis=1))
    return x, d


def _lagrange_row(nodes: FloatArray, point: float) -> FloatArray:
    """Weights w with sum_j w_j g(nodes_j) = interpolant of g at point (barycentric)."""
    hit = np.isclose(nodes, point, rtol=0, atol=1e-14 * max(1.0, abs(point)))
    if np.any(hit):
        row = np.zeros(len(nodes))
        row[np.argmax(hit)] = 1.0
        return row
    n = len(nodes) - 1
    w = (-1.0) ** np.arange(n + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    t = w / (point - nodes)
    return t / t.sum()


def discretisation_size(f: NumericQuasiPolynomial, radius: float) -> int:
    return int(np.clip(np.ceil(1.2 * radius * f.max_delay) + 16, 16, 400))


def scaled(f: NumericQuasiPolynomial) -> tuple[NumericQuasiPolynomial, float]:
    """f(w0 sigma) with w0 the geometric mean root modulus of p_0, for a well-scaled matrix."""
    c0 = f.terms[0.0]
    n = f.degree
    w0 = float(abs(c0[0] / c0[n]) ** (1.0 / n)) if n and c0[0] != 0 else 1.0
    if not np.isfinite(w0) or w0 <= 0:
        w0 = 1.0
    powers = w0 ** np.arange(n + 1)
    terms = {tau * w0: c * powers[: len(c)] for tau, c in f.terms.items()}
    return NumericQuasiPolynomial(terms), w0


def approximate_roots(f: NumericQuasiPolynomial, nodes: int | None = None) -> ComplexArray:
    """Eigenvalues of the Chebyshev discretisation of the generator (unpolished)."""
    n = f.degree
    if n == 0:
        return np.zeros(0, dtype=complex)
    g, w0 = scaled(f)
    return w0 * _generator_eigenvalues(g, nodes)


def _generator_eigenvalues(f: NumericQuasiPolynomial, nodes: int | None) -> ComplexArray:
    n = f.degree
    lead = f.terms[0.0][n]
    tau_max = f.max_delay
    # Companion matrices: x^(n) = -sum_k sum_j (c_kj / lead) x^(j)(t - tau_k).
    blocks: dict[float, FloatArray] = {}
    for tau, c in f.terms.items():
        a = np.zeros((n, n))
        row = -np.asarray(c[:n], dtype=float) / lead
        a[-1, : len(row)] = row
        if tau == 0.0:
            a[:-1, 1:] += np.eye(n - 1)
        blocks[tau] = a
    if tau_max == 0.0:
        return np.linalg.eigvals(blocks[0.0]).astype(complex)
    m = nodes if nodes is not None else discretisation_size(f, cauchy_radius(f))
    return generator_eigenvalues(blocks, tau_max, m)


class WorkBoundError(Exception):
    """The work counted under :func:`bounded_work` reached its bound."""


_budgets: list[float] = []
"""The remaining work of each :func:`bounded_work` open in this process, innermost last."""


@contextmanager
def bounded_work(limit: float) -> Iterator[None]:
    """Count the spectral solves' work inside: each eigenvalue problem of N states costs N^3
    (its flops, to a constant); past ``limit`` the next one raises :class:`WorkBoundError`. A bound
    by count, the same on every machine (a search that needs more is said to be unfinished,
    not left to run for minutes)."""
    _budgets.append(limit)
    try:
        yield
    finally:
        _budgets.pop()


def _charge(size: int) -> None:
    if _budgets:
        _budgets[-1] -= float(size) ** 3
        if _budgets[-1] < 0:
            raise WorkBoundError


def generator_eigenvalues(blocks: dict[float, FloatArray], tau_max: float, m: int
                          ) -> ComplexArray:
    """Eigenvalues of the Chebyshev discretisation, on m + 1 nodes of [-tau_max, 0], of the
    generator of x'(t) = sum_tau A_tau x(t - tau) (``blocks`` maps each delay to its n x n
    A_tau; a delay equation of any order, in first-order form)."""
    n = next(iter(blocks.values())).shape[0]
    x, d = _cheb(m)
    theta = tau_max * (x - 1.0) / 2.0  # theta_0 = 0, theta_m = -tau_max
    size = n * (m + 1)
    _charge(size)
    big = np.zeros((size, size))
    big[n:, :] = np.kron((2.0 / tau_max) * d[1:, :], np.eye(n))
    for tau, a in blocks.items():
        weights = _lagrange_row(theta, -tau)
        big[:n, :] += np.kron(weights[None, :], a)
    return np.linalg.eigvals(big).astype(complex)


def polish(f: NumericQuasiPolynomial, guesses: ComplexArray, iterations: int = 30
           ) -> tuple[ComplexArray, NDArray[np.bool_]]:
    """Newton's method on f from each guess; returns roots and which converged."""
    s = np.asarray(guesses, dtype=complex).copy()
    scale = 1.0 + np.abs(s)
    converged = np.zeros(len(s), dtype=bool)
    for _ in range(iterations):
        fs, ds = f(s), f.derivative(s)
        ok = ds != 0
        step = np.where(ok, fs / np.where(ok, ds, 1.0), 0.0)
        s = s - step
        converged = np.abs(step) <= 1e-12 * scale
        if np.all(converged):
            break
    return s, converged


@dataclass(frozen=True)
class RootCount:
    """Roots of f in the closed right half-plane, and the rightmost root found."""

    unstable: int
    rightmost: complex
    roots: ComplexArray


def count_unstable(f: NumericQuasiPolynomial, nodes: int | None = None) -> RootCount:
    """Number of roots with Re s > 0 (multiplicity by distinct polished roots).

    Eigenvalues of the discretisation in the region that matters (Re s > -|s|/10 - 1, |s| <= 2R)
    are polished with Newton's method; a root counts once however many eigenvalues
    converge to it.
    """
    f.require_retarded()
    radius = cauchy_radius(f)
    if f.max_delay * radius < 0.1:
        # Delay short against every root that matters: the roots move O(tau) from those of the
        # merged polynomial (exp(-s tau) -> 1), and the other roots of the quasi-polynomial lie
        # far in the left half-plane (Re s ~ -ln(.)/tau). Collocation on so short an interval
        # would be ill-conditioned, so start Newton from the merged polynomial's roots.
        merged = np.zeros(f.degree + 1)
        for c in f.terms.values():
            merged[: len(c)] += c
        eig = np.roots(merged[::-1]).astype(complex)
    else:
        eig = approximate_roots(f, nodes)
    if eig.size == 0:
        return RootCount(0, complex(-np.inf), eig)
    order = np.argsort(-eig.real)
    eig = eig[order]
    # Only eigenvalues that can be, or sit next to, right-half-plane roots are polished: far to
    # the left exp(-s tau) overflows and nothing there changes the count.
    reach = 2.0 * radius + 1.0
    left_limit = -50.0 / f.max_delay if f.max_delay > 0 else -np.inf
    near = eig[((np.abs(eig) <= reach) & (eig.real > left_limit)) | (eig.real > 0)]
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        roots, ok = polish(f, near)
    ok &= np.isfinite(roots)
    roots = roots[ok]
    distinct: list[complex] = []
    for r in roots:
        if not any(abs(r - q) <= 1e-7 * (1.0 + abs(q)) for q in distinct):
            distinct.append(complex(r))
    arr = np.array(distinct, dtype=complex)
    if arr.size == 0:
        return RootCount(int(np.sum(eig.real > 0)), complex(eig[0]), eig)
    unstable = int(np.sum(arr.real > 0))
    rightmost = complex(arr[np.argmax(arr.real)])
    return RootCount(unstable, rightmost, arr)

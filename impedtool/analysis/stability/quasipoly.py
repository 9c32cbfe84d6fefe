"""Quasi-polynomials f(s) = sum_k p_k(s) exp(-s tau_k) with symbolic delay exponents.

A term's key is a tuple of integer exponents (n_1, ..., n_d) of the delay factors
exp(-s T_i), so that the same quasi-polynomial can be evaluated for any delays
(needed to scale delays for the delay margin). Polynomial coefficients are stored
lowest power first (numpy.polynomial convention).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as P
from numpy.typing import NDArray

from impedtool.core.arrays import FloatArray

Key = tuple[int, ...]

ComplexArray = NDArray[Any]


def _trim(c: FloatArray) -> FloatArray:
    c = np.atleast_1d(np.asarray(c, dtype=float))
    nz = np.flatnonzero(c)
    return c[: nz[-1] + 1] if nz.size else np.zeros(1)


@dataclass(frozen=True)
class QuasiPolynomial:
    """sum over keys n of poly_n(s) * prod_i exp(-s n_i T_i)."""

    nvars: int
    terms: dict[Key, FloatArray] = field(default_factory=dict)

    @classmethod
    def poly(cls, coefficients: Sequence[float] | FloatArray, nvars: int) -> QuasiPolynomial:
        """A plain polynomial, coefficients lowest power first."""
        return cls(nvars, {(0,) * nvars: _trim(np.asarray(coefficients, dtype=float))})

    @classmethod
    def delay(cls, index: int, nvars: int) -> QuasiPolynomial:
        """exp(-s T_index)."""
        key = tuple(1 if i == index else 0 for i in range(nvars))
        return cls(nvars, {key: np.ones(1)})

    def _combine(self, pairs: Iterable[tuple[Key, FloatArray]]) -> QuasiPolynomial:
        out: dict[Key, FloatArray] = {}
        for key, c in pairs:
            out[key] = P.polyadd(out[key], c) if key in out else np.asarray(c, dtype=float)
        return QuasiPolynomial(self.nvars, {k: _trim(v) for k, v in out.items()
                                            if np.any(_trim(v) != 0)})

    def __add__(self, other: QuasiPolynomial | float) -> QuasiPolynomial:
        if not isinstance(other, QuasiPolynomial):
            other = QuasiPolynomial.poly([float(other)], self.nvars)
        return self._combine([*self.terms.items(), *other.terms.items()])

    __radd__ = __add__

    def __mul__(self, other: QuasiPolynomial | float) -> QuasiPolynomial:
        if not isinstance(other, QuasiPolynomial):
            return QuasiPolynomial(self.nvars, {k: v * float(other) for k, v in self.terms.items()})
        pairs = []
        for k1, c1 in self.terms.items():
            for k2, c2 in other.terms.items():
                pairs.append((tuple(a + b for a, b in zip(k1, k2, strict=True)), P.polymul(c1, c2)))
        return self._combine(pairs)

    __rmul__ = __mul__

    def by_delay(self, delays: Sequence[float]) -> dict[float, FloatArray]:
        """Terms grouped by their numeric delay sum n . T."""
        out: dict[float, FloatArray] = {}
        for key, c in self.terms.items():
            tau = float(np.dot(key, delays)) if self.nvars else 0.0
            tau = round(tau, 15)
            out[tau] = P.polyadd(out[tau], c) if tau in out else c
        return {tau: _trim(c) for tau, c in out.items()}

    def at(self, delays: Sequence[float]) -> NumericQuasiPolynomial:
        """This quasi-polynomial with numeric delays."""
        return NumericQuasiPolynomial(self.by_delay(delays))

    def __call__(self, s: ComplexArray | complex, delays: Sequence[float]) -> ComplexArray:
        return self.at(delays)(s)

    def derivative(self, s: ComplexArray | complex, delays: Sequence[float]) -> ComplexArray:
        """df/ds, including the -tau exp(-s tau) of each delayed term."""
        return self.at(delays).derivative(s)


@dataclass(frozen=True)
class NumericQuasiPolynomial:
    """f(s) = sum over tau of poly_tau(s) exp(-s tau), coefficients lowest power first."""

    terms: dict[float, FloatArray]

    @property
    def degree(self) -> int:
        """Degree of the undelayed term (-1 if there is none)."""
        return len(self.terms[0.0]) - 1 if 0.0 in self.terms else -1

    @property
    def max_delay(self) -> float:
        return max(self.terms) if self.terms else 0.0

    def require_retarded(self) -> None:
        """Raise :class:`NeutralTypeError` unless every delayed term has lower degree than
        the undelayed one (retarded type: finitely many roots in any right half-plane)."""
        n = self.degree
        if n < 0:
            raise NeutralTypeError("no undelayed term")
        for tau, c in self.terms.items():
            if tau and len(c) - 1 >= n:
                raise NeutralTypeError(
                    f"delayed term of degree {len(c) - 1} >= {n}: neutral or advanced type")

    def __call__(self, s: ComplexArray | complex) -> ComplexArray:
        s = np.asarray(s, dtype=complex)
        out = np.zeros_like(s)
        for tau, c in self.terms.items():
            v = P.polyval(s, c)
            out = out + (v * np.exp(-s * tau) if tau else v)
        return out

    def derivative(self, s: ComplexArray | complex) -> ComplexArray:
        s = np.asarray(s, dtype=complex)
        out = np.zeros_like(s)
        for tau, c in self.terms.items():
            dv = P.polyval(s, P.polyder(c)) if len(c) > 1 else np.zeros_like(s)
            out = out + ((dv - tau * P.polyval(s, c)) * np.exp(-s * tau) if tau else dv)
        return out


class NeutralTypeError(ValueError):
    """A delayed term has the degree of the undelayed one: the equation is of neutral type."""


def compose(coefficients: Sequence[QuasiPolynomial], damping: float,
            stiffness: float) -> QuasiPolynomial:
    """sum_m u^m C_m(s) with u = B s + K: the characteristic function at one design."""
    nvars = coefficients[0].nvars
    u = QuasiPolynomial.poly([stiffness, damping], nvars)
    total = QuasiPolynomial(nvars)
    power = QuasiPolynomial.poly([1.0], nvars)
    for c in coefficients:
        total = total + power * c
        power = power * u
    return total

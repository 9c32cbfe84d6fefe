"""Stability of impedance control in contact with computational delay (report chapter 5).

- :mod:`impedtool.analysis.stability.models`: characteristic functions of the single- and dual-arm loops,
  and the zero-delay Routh closed form (eqs. 5-6 to 5-12);
- :mod:`impedtool.analysis.stability.boundary`: exact crossing curves in the (B, K) plane, stable
  stiffness intervals, delay margins;
- :mod:`impedtool.analysis.stability.spectral`: rightmost roots by spectral discretisation;
- :mod:`impedtool.analysis.stability.quasipoly`: quasi-polynomial arithmetic;
- :mod:`impedtool.analysis.stability.sweep`: parameter sweeps over the machine's cores.
"""

"""Rendering of command results: JSON reports, rich tables, plots (matplotlib, lazily)."""

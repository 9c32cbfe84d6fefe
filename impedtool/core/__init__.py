"""Plumbing every layer shares: the records vocabulary, errors, files, units, JSON field rules,
workers and the command result."""

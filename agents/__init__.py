"""Agents and benchmarks for the MEPaM haptic environment."""

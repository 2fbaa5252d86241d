"""Metrics computed from logged simulation state."""

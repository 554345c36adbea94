"""Simulated CCR plant node."""

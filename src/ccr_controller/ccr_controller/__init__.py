"""Midpoint controllers of the CCR (adaptive, nominal, baseline) and their node."""

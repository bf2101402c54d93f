"""Studies: measuring the method.

Owns the task benchmark's trials (`benchmark`) and its figures (`summary`), the SCT-vs-exact
crosscheck (`crosscheck`), result files (`results`), scenes restarted from stored poses
(`scenes`), statistics with their intervals (`stats`) and plots (`plots`).

May import: `core`, `perception`, `planning`, `sim`.
"""

"""Offline tools on simulation: the observer's tuning, identification from a recording, the
comparison with tuned baselines.
"""

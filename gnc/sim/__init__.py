"""Closed-loop verification harness: scenarios, the loop, logs, metrics and plots.

``sim`` consumes compiled bundles through `gnc.rt.runtime` and never builds symbolic expressions.
"""

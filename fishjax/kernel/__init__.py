"""The CPU fast path: a loop's jaxpr lowered to C (``lower``), compiled and cached (``build``).

Used through ``fishjax.engine``; see docs/model.md ("Two executions").
"""

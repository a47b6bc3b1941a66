"""Execution modes (dissertation chapter 7): scenario spaces, the feasibility test, boundary
and volume scenario selection, the Mode Discovery Algorithm and modes as data.

    from fishjax import modes
    lim = modes.boundary_scenarios(modes.CHAPTER7, feasible, {"length": 1e-3, ...})
    run = modes.discover(key, space=modes.CHAPTER7, selection=modes.VolumeSelection(25),
                         cost=modes.Chapter7Tracking(), max_scenarios=5, runs=40)
    mode = run.mode(modes.CHAPTER7, weight_seed=0)       # feasible region + its controller
    mode.save("vol"); modes.Mode.load("vol").contains([[6.4e-2, 2.1e-2, 2.1e9]])
"""
from .discovery import (
                        FULL_SCALE,
                        BoundarySelection,
                        Chapter7Tracking,
                        Discovery,
                        VolumeSelection,
                        boundary_scenarios,
                        discover,
                        repeated_reference,
                        scenario_reference,
)
from .feasibility import fin_feasibility, open_loop_speed, scenario_feasibility
from .mode import Mode
from .space import CHAPTER7, FIN, ScenarioSpace, chapter7_scenario, contiguous_span, inside_box, reference_args

__all__ = ["CHAPTER7", "FIN", "ScenarioSpace", "chapter7_scenario", "reference_args", "fin_feasibility",
           "scenario_feasibility", "open_loop_speed", "Mode", "discover", "Discovery", "BoundarySelection", "VolumeSelection",
           "boundary_scenarios", "Chapter7Tracking", "contiguous_span", "inside_box", "scenario_reference", "repeated_reference", "FULL_SCALE"]

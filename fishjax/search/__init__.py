"""Search machinery: problems, optimisers (init / ask / tell over fishjax.struct states),
hypervolume and the run driver. All optimisers minimise; genomes live in [0, 1]."""
from .base import Algorithm, SOState
from .checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from .de import DE, DEParams, sample_distinct
from .driver import make_step, run, run_scan
from .eea import EEA, EEAState
from .evosax_strategy import EvosaxState, EvosaxStrategy
from .ga import GA, GAParams
from .hill_climber import HillClimber, HillClimberParams
from .hypervolume import hypervolume, hypervolume_2d
from .nsga2 import NSGA2, NSGA2Params, NSGA2State, constrained_dominance, crowding_distance, nondominated_rank
from .problem import Problem, bnh, rosenbrock, sphere, srn, zdt1, zdt2, zdt3, zdt4, zdt6
from .result import Designs, RunResult, first_front

__all__ = [
    "Algorithm", "CheckpointError", "DE", "Designs", "first_front", "DEParams", "EEA", "EEAState", "EvosaxState", "EvosaxStrategy", "GA", "GAParams", "HillClimber", "HillClimberParams", "NSGA2", "NSGA2Params",
    "NSGA2State", "SOState", "Problem", "RunResult", "bnh", "constrained_dominance", "crowding_distance",
    "hypervolume", "hypervolume_2d", "load_checkpoint", "make_step", "nondominated_rank", "rosenbrock",
    "run", "run_scan", "sample_distinct", "save_checkpoint", "sphere", "srn", "zdt1", "zdt2", "zdt3", "zdt4", "zdt6",
]

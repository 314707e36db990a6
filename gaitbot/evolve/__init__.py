"""The thesis's genetic algorithm and its runs (THESIS.md §5).

- ``ga``: the settings (``GAConfig``, thesis defaults) and the operators (rank, parent draw,
  one-point crossover, k-bit mutation, ``breed``).
- ``run``: the run folder, the loop, checkpoints and exact resume; evaluation injected.
- ``twin_backend``: the MuJoCo twin as the evaluation (``TwinEvaluator``), ``evolve`` and
  ``resume`` for a model, best.json.
- ``experiment``: the thesis experiment (thesis-1/2/3 × seeds) and its figure.
- ``plot``: fitness.png and the experiment figure.
"""

from gaitbot.evolve.ga import GAConfig, GAConfigError, Origin, breed, rank_order
from gaitbot.evolve.run import (
                                Evaluation,
                                GenerationStats,
                                RunFolderError,
                                RunResult,
                                create_run,
                                deterministic_history,
                                read_history,
                                read_lineage,
                                run_generations,
)

__all__ = ["GAConfig", "GAConfigError", "Origin", "breed", "rank_order", "Evaluation",
           "GenerationStats", "RunFolderError", "RunResult", "create_run", "deterministic_history",
           "read_history", "read_lineage", "run_generations"]

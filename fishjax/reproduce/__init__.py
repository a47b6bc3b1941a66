"""The reproduction pipeline: the commands that run, calibrate, vary and publish the registered
experiments (:mod:`fishjax.experiments`), each a module with a ``main(argv)``:

- :mod:`.queue`: every experiment as one resumable queue, each after the ones it reads and
  otherwise cheapest first (``fishjax queue``, ``python scripts/run_all.py``);
- :mod:`.calibrate`: re-fit the model's calibrated constants by their rules (``fishjax calibrate``,
  ``python scripts/calibrate.py``);
- :mod:`.sensitivity`: the queues of the model's other readings and docs/sensitivity.md
  (``fishjax sensitivity``, ``python scripts/sensitivity.py``);
- :mod:`.publish`: copy finished runs into docs/results and regenerate docs/REPRODUCTION.md
  and docs/runs.md (``fishjax publish``, ``python scripts/publish_results.py``);
- :mod:`.migrate`: rewrite, once, a run's EEA and mode-discovery checkpoints of fishjax 0.8 and
  earlier in the current format, stamped with the run's identity if it is on the current model
  (``python scripts/migrate_checkpoints.py docs/results``).

An entry point (floor 6 of docs/architecture.md, beside :mod:`fishjax.cli`, which calls it):
importing this package imports none of them. Paths default to the checkout's (``ROOT``).
"""
from pathlib import Path

#: The checkout: its results/, checkpoints/ and docs/ are the pipeline's defaults.
ROOT = Path(__file__).resolve().parents[2]

"""``python scripts/run_all.py ...``: the run queue, :mod:`fishjax.reproduce.queue` (also ``fishjax queue ...``)."""
from fishjax.reproduce.queue import main

if __name__ == "__main__":
    raise SystemExit(main())

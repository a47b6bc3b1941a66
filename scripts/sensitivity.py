"""``python scripts/sensitivity.py ...``: the sensitivity queues and docs/sensitivity.md, :mod:`fishjax.reproduce.sensitivity` (also ``fishjax sensitivity ...``)."""
from fishjax.reproduce.sensitivity import main

if __name__ == "__main__":
    raise SystemExit(main())

"""``python scripts/migrate_checkpoints.py [DIR ...] [--dry-run]``: rewrite a run's EEA and mode-discovery
checkpoints of an older fishjax in the current format, and stamp its search-driver checkpoints that
record no identity, :mod:`fishjax.reproduce.migrate`."""
from fishjax.reproduce.migrate import main

if __name__ == "__main__":
    raise SystemExit(main())

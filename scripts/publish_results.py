"""``python scripts/publish_results.py ...``: publishing, :mod:`fishjax.reproduce.publish` (also ``fishjax publish ...``)."""
from fishjax.reproduce.publish import main

if __name__ == "__main__":
    raise SystemExit(main())

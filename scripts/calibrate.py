"""``python scripts/calibrate.py ...``: calibration, :mod:`fishjax.reproduce.calibrate` (also ``fishjax calibrate ...``)."""
from fishjax.reproduce.calibrate import main

if __name__ == "__main__":
    raise SystemExit(main())

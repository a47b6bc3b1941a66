"""``python -m fishjax ...``: the ``fishjax`` command line (:func:`fishjax.cli.main`)."""
from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())

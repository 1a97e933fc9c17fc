"""``python -m lyajax ...``: the ``lyajax`` command without the installed script (e.g. with
the project on ``PYTHONPATH`` only)."""

from lyajax.cli import main

raise SystemExit(main())

"""``python -m repik``: the ``repik`` command."""

from repik.cli import main

raise SystemExit(main())

"""``python -m dyngrasp.cli``: the ``dyngrasp`` command."""

from dyngrasp.cli import main

raise SystemExit(main())

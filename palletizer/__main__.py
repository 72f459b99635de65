"""`python -m palletizer`: the same command line as the `palletizer` script."""

from palletizer.cli import main

raise SystemExit(main())

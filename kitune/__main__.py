"""``python -m kitune`` runs the ``kitune`` command line."""

import sys

from .reports.cli import main

sys.exit(main())

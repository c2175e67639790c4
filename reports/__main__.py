"""``python -m reports`` runs the ``kitune`` command line."""

import sys

from .cli import main

sys.exit(main())

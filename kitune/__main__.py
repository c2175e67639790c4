"""``python -m kitune`` runs the ``kitune`` command line."""

import sys

from .reports.cli import entry

if __name__ == "__main__":   # not when a worker process (Dask's, spawned) imports it again
    sys.exit(entry())

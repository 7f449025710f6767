"""``python -m controlbasis``: the ``controlbasis`` command line (:mod:`controlbasis.cli`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())

"""``python -m bench``: the grfbench command line (see :mod:`bench.cli`)."""

import sys

from bench.cli import main

sys.exit(main())

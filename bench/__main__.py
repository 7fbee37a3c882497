"""``python -m bench``: the grfbench command line (see :mod:`bench.cli.main`)."""

import sys

from bench.cli.main import main

sys.exit(main())

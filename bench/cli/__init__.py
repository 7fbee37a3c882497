"""The ``grfbench`` command line.

* :mod:`bench.cli.arguments`: the command grammar (argparse), shared with ``grfbench reproduce``;
* :mod:`bench.cli.main`: the entry point; nothing imports it but ``python -m bench``.
"""

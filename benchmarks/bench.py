"""``python benchmarks/bench.py [--json FILE] [--quick]``: the same as ``teleobs bench``."""

import sys

from teleobs.cli import main

sys.exit(main(["bench", *sys.argv[1:]]))

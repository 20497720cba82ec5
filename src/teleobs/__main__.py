"""``python -m teleobs`` is the ``teleobs`` command."""

import sys

from .cli import main

sys.exit(main())

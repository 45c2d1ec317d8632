"""``python -m fomuav_link`` is the ``fomuav`` command."""

import sys

from .cli import main

sys.exit(main())

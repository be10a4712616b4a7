"""``python -m pendubot``: the same as the ``pendubot`` command."""

import sys

from .cli.main import main

sys.exit(main())

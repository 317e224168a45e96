"""``python -m partwarp``: the ``partwarp`` command."""

import sys

from partwarp.cli import main

sys.exit(main())

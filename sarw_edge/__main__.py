"""``python -m sarw_edge``: the ``sarw-edge`` command."""

import sys

from sarw_edge.cli import main

sys.exit(main())

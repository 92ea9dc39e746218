"""``python -m regen_mj.cli``: the ``regen-mj`` command."""

import sys

from .app import main

sys.exit(main())

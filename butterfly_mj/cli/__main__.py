"""``python -m butterfly_mj.cli``: the ``butterfly-mj`` command."""

import sys

from butterfly_mj.cli import main

sys.exit(main())

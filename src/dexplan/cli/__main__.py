"""``python -m dexplan.cli``: the same as the ``dexplan`` command."""

import sys

from dexplan.cli import main

sys.exit(main())

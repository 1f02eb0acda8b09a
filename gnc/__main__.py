"""``python -m gnc``: the command line (the same as the ``gnc`` script)."""

import sys

from gnc.cli import main

sys.exit(main())

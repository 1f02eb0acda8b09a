import sys

from gnc.cli import main

sys.exit(main())

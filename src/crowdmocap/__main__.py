"""``python -m crowdmocap``: the command line."""

import sys

from crowdmocap.cli import main

sys.exit(main())

"""``python -m crowdmocap``: the command line."""

import os
import sys

try:
    from crowdmocap.cli import run
except KeyboardInterrupt:  # interrupted while importing: nothing was started
    sys.stderr.write("crowdmocap: error: interrupted: nothing was written\n")
    sys.stderr.flush()
    os._exit(130)

run()

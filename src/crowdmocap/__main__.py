"""``python -m crowdmocap``: the command line."""

import sys

try:
    from crowdmocap.cli import main
except KeyboardInterrupt:  # interrupted while importing: nothing was started
    sys.stderr.write("crowdmocap: error: interrupted: nothing was written\n")
    sys.exit(130)

sys.exit(main())

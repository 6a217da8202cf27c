"""``python -m armsync``: the ``armsync`` command line."""

import sys

from armsync.cli import main

sys.exit(main())

"""``python -m armsync.cli``: the ``armsync`` command line (as ``python -m armsync``)."""

import sys

from armsync.entry import main

sys.exit(main())

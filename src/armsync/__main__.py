"""``python -m armsync``: the ``armsync`` command line (:mod:`armsync.entry`)."""

import sys

from armsync.entry import main

sys.exit(main())

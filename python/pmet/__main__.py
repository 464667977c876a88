"""``python -m pmet``: the ``pmet`` command line (:func:`pmet.cli.main`)."""

import sys

from pmet.cli import main

sys.exit(main())

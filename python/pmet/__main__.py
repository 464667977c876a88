import sys

from pmet.cli import main

sys.exit(main())

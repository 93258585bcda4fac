"""`python -m drake_mm.cli`: the `drake-mm` command."""

import sys

from drake_mm.cli.app import main

sys.exit(main())

"""`python -m theodolite.dev.benchreport [--out DIR] [--suite NAME] [--quick]`."""

import sys

from theodolite.dev.benchreport.report import main

sys.exit(main())

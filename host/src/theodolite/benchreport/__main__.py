"""`python -m theodolite.benchreport [--out DIR] [--suite NAME] [--quick]`."""

import sys

from theodolite.benchreport.report import main

sys.exit(main())

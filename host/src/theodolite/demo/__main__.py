"""`python -m theodolite.demo [--out DIR] [--quick]`."""

import sys

from theodolite.demo.runner import main

sys.exit(main())

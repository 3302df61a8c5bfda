"""`python -m theodolite.dev.demo [--out DIR] [--quick]`."""

import sys

from theodolite.dev.demo.runner import main

sys.exit(main())

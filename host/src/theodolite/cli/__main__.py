"""`python -m theodolite.cli`: the same as the `theodolite` command."""

import sys

from theodolite.cli import main

sys.exit(main())

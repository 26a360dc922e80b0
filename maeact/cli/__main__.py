"""`python -m maeact.cli ...` (what `torchrun -m maeact.cli train ...` runs on every process)."""

import sys

from maeact.cli import main

sys.exit(main())

"""``python -m phr_sim.cli``: the ``phr`` command."""

import sys

from phr_sim.cli import main

sys.exit(main())

"""``python -m smnn_pin.studies.real_loop``."""

import sys

from .study import main

sys.exit(main())

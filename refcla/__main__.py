"""``python -m refcla`` is the ``refcla`` command."""

import sys

from refcla.cli import main

sys.exit(main())

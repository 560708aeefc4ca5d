"""``python -m explore`` is the ``explore`` command."""
import sys

from .cli import main

sys.exit(main())

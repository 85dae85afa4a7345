"""``python -m hystjax.cli``: the ``hystjax`` command."""

import sys

from . import main

sys.exit(main())

"""``python -m sstt_mj.cli``: the same as the ``sstt`` command."""

import sys

from sstt_mj.cli import main

sys.exit(main())

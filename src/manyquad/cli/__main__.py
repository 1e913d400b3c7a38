"""``python -m manyquad.cli`` (what torchrun runs): the ``manyquad`` command line."""

import sys

from manyquad.cli import main

sys.exit(main())

"""``python -m motorlab …`` is the ``motorlab`` command."""
import sys

from motorlab.pipeline.cli import main

sys.exit(main())

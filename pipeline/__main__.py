import sys

from motorlab.pipeline.cli import main

sys.exit(main())

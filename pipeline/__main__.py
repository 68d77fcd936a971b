import sys

from motorlab.pipeline.cli.main import main

sys.exit(main())

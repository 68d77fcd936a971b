"""Run the real `motorlab` CLI with one fault injected (used by the reliability tests).

usage: python _inject.py MODE [motorlab args...]

MODE
  delete-between:STAGE  delete STAGE's blobs after the engine's check (Store.has) and before it
                        opens them (Store.load): the GC/reader race of RELIABILITY.md promise 9.
  erofs                 every write under $MOTORLAB_STORE fails with EROFS (a read-only store
                        for root, who ignores permission bits; used if bind mounts are unavailable).
  hold-first-load:DIR   the first Store.load (after the engine checked its hits) creates DIR/held
                        and waits for DIR/release: a window in which a test runs `motorlab gc`.
  enospc[:STAGE]        writes of objects into the store's tmp/ fail with ENOSPC (disk full),
                        optionally only while STAGE is being committed.
  enospc-after:BYTES    the disk under $MOTORLAB_STORE fills up after BYTES bytes: every
                        os.write to a file opened under the store past that budget fails with
                        ENOSPC (what `import` sees on a full disk; independent of how it writes).
"""
from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _faults import apply, install_in_workers  # noqa: E402

mode, argv = sys.argv[1], sys.argv[2:]
apply(mode)
install_in_workers(mode)

from motorlab.pipeline.cli.main import main  # noqa: E402

sys.exit(main(argv))

"""The content-addressed artifact store.

Layout under the store root::

    objects/ab/<sha256>          immutable blobs (content-addressed)
    manifests/ab/<key>.json      one manifest per stage key (written last: its presence = commit)
    index/<stage>.json           the latest key committed for a stage name (for `plan` reasons)
    verified/<sha256>            "digest checked" stamps (size, mtime, inode) — verification on first use
    tmp/                         in-flight commits; leftovers of dead writers are cleaned up
    locks/<key>.lease            leases that avoid duplicate work (correctness never needs them)
    quarantine/                  entries found bad, moved aside with the reason
    runs/<run>.json              run records (GC roots); sweeps/<sweep>/<job>.json job records
    validated/<digest>           stamps of config subtrees already checked (pipeline.cli.app)
    pins/<name>                  pinned keys (GC roots); <name> is a plain name (pipeline.safepath)
    motorlab-store.json          the marker: {"format": "motorlab.store", "version": 1}

The marker is written when the store is created (its first write into a missing or empty
directory). ``gc``, ``verify --repair`` and ``import`` refuse a directory without it, so they can
never act on a directory that is not a store (a git repository, a home directory). A store made
by an older Motorlab has no marker; it is recognised by its layout (nothing at its top level but
directories named as above), read, but never written to or deleted from until it is adopted
once, explicitly: ``motorlab verify --adopt DIR``.
A non-empty directory that is neither is never written to.

Commit protocol: write parts into ``tmp/<unique>/``, fsync each, move each into ``objects/`` by
rename, write the manifest into the temp dir, fsync, then hard-link it to its final name (which
fails if another writer got there first: the first complete writer wins; the loser verifies the
winner and uses it), fsync the directory. A key without a valid manifest does not exist.

Safety rules (RELIABILITY.md promises 5 and 9):

* Nothing is read or written through a symlink inside the store: every path below the root is
  checked component by component (``_safe``) and files are opened with ``O_NOFOLLOW``.
* Every temporary file (commits, stamps, index and run records, the writability probe) lives in
  ``tmp/`` and is named ``<label>.<host>.<pid>.<random>``, so ``clean_tmp`` can remove what a
  killed writer left behind.
* An object that already exists is reused only after its digest is checked (or its stamp is
  valid); a bad one is replaced. Reusing an object or reading an entry refreshes its mtime, so
  ``motorlab gc`` (which keeps recent manifests and objects) keeps what running jobs use.

The class is split along its jobs: :mod:`~motorlab.pipeline.store.layout` (constants, errors,
file primitives), ``reads``, ``commits``, ``leases``, ``listing`` and ``exchange`` (pins, records,
the API packs and remotes use); :class:`Store` composes them."""
from __future__ import annotations

import logging

from motorlab.pipeline.store.commits import _Commits
from motorlab.pipeline.store.exchange import _Exchange
from motorlab.pipeline.store.layout import (  # noqa: F401 (the store's public names)
    FORMATS,
    HEX64,
    KINDS,
    LAYOUT,
    MARKER,
    MAX_MANIFEST,
    MAX_RECORD,
    NAME,
    SCHEMA,
    STORE_FORMAT,
    CorruptEntry,
    Entry,
    StoreError,
    _file_digest,
    _fsync_dir,
    _NotRegular,
    _pid_alive,
    _read_nofollow,
    _write_file,
)
from motorlab.pipeline.store.leases import Lease, _Leases  # noqa: F401
from motorlab.pipeline.store.listing import _Listing
from motorlab.pipeline.store.reads import _Reads

log = logging.getLogger("motorlab.store")


class Store(_Exchange, _Commits, _Reads, _Leases, _Listing):
    """A local (or shared-filesystem) content-addressed store rooted at ``root``."""

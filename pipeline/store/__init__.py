"""Layer 2 of 6 — the content-addressed store: layout and commits, leases, roots / pins / records,
serialisation of artifacts, packs, remotes and garbage collection. Imports only ``core``."""

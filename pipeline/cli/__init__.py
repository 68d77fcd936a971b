"""Layer 6 of 6 — the ``motorlab`` command: one module per verb family and the Hydra app."""

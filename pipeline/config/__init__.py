"""Layer 4 of 6 — Hydra configs: composition and search paths, resolvers, the schema and
pre-validation that ``plan`` runs, presets. The only layer besides ``cli`` that touches Hydra."""

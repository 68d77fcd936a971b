"""Layer 3 of 6 — running a stage graph: the graph as data, cache keys (fingerprints of code,
files and libraries), instantiation of ``_target_`` subtrees, executors and the engine. Imports
``core`` and ``store``."""

"""Layer 1 of 6 — where things are: paths, project discovery, the one place that decides what may
be written or deleted (safepath), canonical JSON and digests, Motorlab 0.1's names. Imports no
other layer."""

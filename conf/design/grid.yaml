# Regular grid in activation space (thesis §4.2: 39,000 grid samples over 6 muscles), rows in
# itertools.product order (last muscle fastest). levels: null -> ceil(n^(1/dim)) per axis (n =
# 39000, dim = 6 -> 6 levels, 0, 0.2, ..., 1, 46,656 points); subset: even keeps n of them at
# evenly spaced product-order positions (first: the first n). For a complete grid give levels,
# e.g. levels: [6, 6, 6, 6, 6, 5] with n = 38880. n and dim come from the scale and the plant.
kind: grid
levels: null
subset: even

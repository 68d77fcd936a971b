# One uniform random point in each of n equal cells of a grid (levels: null -> ceil(n^(1/dim))
# per axis; if that grid has more than n cells, n distinct cells are drawn at random).
kind: stratified
levels: null

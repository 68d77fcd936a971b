# Minutes, for CI and a first look.
name: quick
n_train: 2000
n_test: 100
chunk: 2000      # rows per cached simulate chunk

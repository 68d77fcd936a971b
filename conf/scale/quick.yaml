# Minutes, for CI and a first look.
name: quick
n_train: 2000
n_test: 100

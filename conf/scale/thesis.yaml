# The thesis's sample counts.
name: thesis
n_train: 39000
n_test: 500

# Plain random Latin hypercube (thesis §5.4: "500 activations in a Latin hypercube").
kind: lhs
centered: false

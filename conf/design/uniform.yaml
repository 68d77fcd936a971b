# Independent uniform random activations (simple random sample; thesis ch. 3 test points).
kind: uniform

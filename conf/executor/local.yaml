# Sharded stages run their chunks in local worker processes (workers: 1 = in-process).
kind: local
workers: 2

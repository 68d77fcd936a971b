# Runs the experiment and the tests; the Motorlab store is cached under the experiment's
# `motorlab key` (one digest of every stage key), so an unchanged project computes nothing.
name: ci
on: [push, pull_request]
jobs:
  experiment:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      # Motorlab installed the way it was where `motorlab new` ran ({{motorlab_note}})
      - run: python -m venv .venv && .venv/bin/pip install {{motorlab_install}} && .venv/bin/pip install -e '.[test]'
      - id: key
        run: echo "key=motorlab-$(.venv/bin/motorlab key experiment={{package}})" >> "$GITHUB_OUTPUT"
      - uses: actions/cache/restore@v4
        with: {path: store.tgz, key: "${{ steps.key.outputs.key }}", restore-keys: "motorlab-"}
      - run: test -f store.tgz && .venv/bin/motorlab import store.tgz || echo "cold store"
      - run: .venv/bin/motorlab run experiment={{package}}
      - run: .venv/bin/python -m pytest -q
      - run: .venv/bin/motorlab export experiment={{package}} --to store.tgz
      - uses: actions/cache/save@v4
        with: {path: store.tgz, key: "${{ steps.key.outputs.key }}"}

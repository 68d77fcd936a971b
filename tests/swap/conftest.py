"""Helpers for the swap-point tests: compose, validate and key a config in-process."""
from __future__ import annotations

import pytest

MODELS = "tests/models"


@pytest.fixture()
def keyed(tmp_path, monkeypatch):
    """keyed(*overrides) -> (plain config, engine, {stage: key}) with an empty temporary store."""
    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))

    def run(*overrides: str):
        from motorlab.pipeline.cli.app import build, compose, to_plain

        ov = list(overrides)
        plain = to_plain(compose(ov))
        graph, engine, targets = build(plain, ov)
        return plain, engine, {n: engine.key(n) for n in graph.needed(targets)}

    return run


@pytest.fixture()
def rejected(keyed):
    """rejected(*overrides) -> the ConfigError message (one line) a config is refused with."""
    from motorlab.pipeline.config.schema import ConfigError

    def run(*overrides: str) -> str:
        with pytest.raises(ConfigError) as e:
            keyed(*overrides)
        msg = str(e.value)
        assert "\n" not in msg, msg
        return msg

    return run

"""Issue 15, item 9: values that used to get past pre-validation and fail inside a stage."""
from __future__ import annotations

import pytest

from tests.helpers import env_for, motorlab


@pytest.mark.parametrize("override,key", [
    ("scale.n_train=2.5", "scale.n_train"),
    ("scale.chunk=0", "scale.chunk"),
    ("executor.workers=abc", "executor.workers"),
    ("executor.workers=0", "executor.workers"),
    ("executor.kind=nope", "executor.kind"),
    ("+executor.nope=1", "executor.nope"),
])
def test_bad_values_rejected_naming_the_key(rejected, override, key):
    msg = rejected("experiment=toy", override)
    assert msg.startswith(key + ":"), msg


@pytest.mark.parametrize("model", ["/etc/passwd", "DIR"])
def test_cli_rejects_a_model_that_is_not_mjcf_before_any_run_dir(tmp_path, model):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    model = str(tmp_path) if model == "DIR" else model
    p = motorlab("run", "experiment=table_4_1", "plant=mjcf", f"plant.model={model}",
                 "plant.site=tip", env=env_for(tmp_path / "store"), cwd=cwd, check=False)
    assert p.returncode != 0
    err = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("motorlab: error: plant.model:"), p.stderr
    assert not (cwd / "outputs").exists()

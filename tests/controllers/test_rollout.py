import io
import json

import numpy as np
import pytest
from mcap.reader import make_reader

from motorlab.controllers.hierarchical import HierarchicalController
from motorlab.controllers.rollout import rollout, rollout_to_mcap
from motorlab.pipeline.config.presets import controller as controller_preset
from motorlab.tasks import CircleTask

ARRAYS = ("t", "target", "fingertip", "velocity", "activation", "velocity_command", "kp", "kd",
          "error", "observed")


def _run(toy, tables, seed, **task_kw):
    c = controller_preset("passive").attach(
        avm_table=tables["avm"], gains_table=tables["gains"], equilibria=tables["equilibria"])
    task = CircleTask(plane="q1q2", radius=0.01, centre=[0.01, 0.0, 0.0], period=1.0,
                      laps=0.5, hold=0.1, **task_kw)
    return rollout(toy, c, task.trajectory(), rng=np.random.default_rng(seed),
                   equilibria=tables["equilibria"])


@pytest.mark.parametrize("dist", [{}, dict(sensory_noise_cm=0.05, sensory_delay_ms=9,
                                           motor_noise=0.02)])
def test_rollout_deterministic(toy, toy_tables, dist):
    a = _run(toy, toy_tables, 7, **dist)
    b = _run(toy, toy_tables, 7, **dist)
    for k in ARRAYS:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    for k in ("avg_error_cm", "max_error_cm", "smoothness"):
        assert a["metrics"][k] == b["metrics"][k]
    if dist:
        c = _run(toy, toy_tables, 8, **dist)
        assert not np.array_equal(a["activation"], c["activation"])


def test_disturbances_need_rng(toy, toy_tables):
    c = HierarchicalController(avm="fixed").attach(avm_table=toy_tables["avm"])
    tr = CircleTask(radius=0.01, centre=[0, 0, 0], motor_noise=0.1).trajectory()
    with pytest.raises(ValueError, match="rng"):
        rollout(toy, c, tr, start="reset")


def test_sensory_delay_shifts_observation(toy, toy_tables):
    rec = _run(toy, toy_tables, 0, sensory_delay_ms=9)
    np.testing.assert_array_equal(rec["observed"][3:], rec["fingertip"][:-3])


def test_mcap_roundtrip(toy, toy_tables):
    rec = _run(toy, toy_tables, 0)
    data = rollout_to_mcap(rec)
    assert data[:8] == b"\x89MCAP0\r\n"
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    topics = {ch.topic for ch in summary.channels.values()}
    assert topics >= {"/target", "/fingertip", "/activation", "/velocity_command", "/gains"}  # + Foxglove (issue 16)
    counts = {summary.channels[c].topic: n
              for c, n in summary.statistics.channel_message_counts.items()}
    assert all(n == len(rec["t"]) for n in counts.values())
    for schema, channel, message in reader.iter_messages(topics=["/fingertip"]):
        assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
        msg = json.loads(message.data)
        assert set(msg) == {"timestamp", "x", "y", "z"}
        assert message.log_time == 0
        assert msg["x"] == pytest.approx(rec["fingertip"][0, 0])
        break
    acts = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/activation"])]
    assert list(acts[5])[1:] == list(toy.muscles)


def test_divergence_is_flagged_and_outputs_stay_finite(toy_tables):
    from motorlab.plants.toy import ToyPlant
    from motorlab.stages.tracking import select_gains

    plant = ToyPlant(nan_above=0.5)  # failure injection: NaN state when u[0] > 0.5
    c = HierarchicalController(avm="fixed", kp=1e4, kd=1.0).attach(avm_table=toy_tables["avm"])
    tr = CircleTask(radius=0.02, centre=[0.02, 0, 0], hold=0.0).trajectory()
    rec = rollout(plant, c, tr, start="reset")
    assert rec["diverged"] and len(rec["t"]) < len(tr)
    assert all(np.all(np.isfinite(rec[k])) for k in ARRAYS)
    m = rec["metrics"]
    assert m["diverged"] and m["avg_error_cm"] is not None
    sel = select_gains(plant=plant, controller=HierarchicalController(avm="fixed"),
                       task=CircleTask(radius=0.02, centre=[0.02, 0, 0], hold=0.0),
                       avm=toy_tables["avm"], kp=[1.0, 1e4], kd=[1.0], start="reset")
    df = sel["table"]
    assert bool(df["diverged"].iloc[1]) and sel["best"] == {"kp": 1.0, "kd": 1.0}
    assert np.all(np.isfinite(df.select_dtypes("number").to_numpy()))

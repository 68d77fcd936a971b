"""Rollout MCAP files carry Foxglove's well-known schemas (issue 16): foxglove.FrameTransform per
body and a foxglove.SceneUpdate with fingertip, target and path; timestamps = simulation time."""
from __future__ import annotations

import io
import json
from collections import defaultdict

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from motorlab.controllers.hierarchical import HierarchicalController
from motorlab.controllers.rollout import rollout, rollout_to_mcap
from motorlab.tasks import CircleTask


def _read(data: bytes):
    reader = make_reader(io.BytesIO(data))
    schemas = {s.name: s for s in reader.get_summary().schemas.values()}
    msgs = defaultdict(list)
    for schema, channel, m in reader.iter_messages():
        assert channel.message_encoding == "json"
        msgs[channel.topic].append((schema, m.log_time, m.publish_time, json.loads(m.data)))
    return schemas, msgs


def _ns(ts: dict) -> int:
    return ts["sec"] * 1_000_000_000 + ts["nsec"]


def _check(rec: dict, bodies: list[str]):
    schemas, msgs = _read(rollout_to_mcap(rec))
    assert {"foxglove.FrameTransform", "foxglove.SceneUpdate"} <= set(schemas)
    for name in ("foxglove.FrameTransform", "foxglove.SceneUpdate"):
        assert schemas[name].encoding == "jsonschema"
        jsonschema.Draft202012Validator.check_schema(json.loads(schemas[name].data))
    v_tf = jsonschema.Draft202012Validator(json.loads(schemas["foxglove.FrameTransform"].data))
    v_sc = jsonschema.Draft202012Validator(json.loads(schemas["foxglove.SceneUpdate"].data))
    t_ns = np.round(np.asarray(rec["t"]) * 1e9).astype(np.int64)
    T = len(t_ns)
    tf, scene = msgs["/tf"], msgs["/scene"]
    frames = bodies + ["fingertip"]
    assert len(tf) == T * len(frames) and len(scene) == T
    for i, (schema, log, pub, msg) in enumerate(tf):
        k, j = divmod(i, len(frames))
        assert schema.name == "foxglove.FrameTransform"
        v_tf.validate(msg)
        assert log == pub == _ns(msg["timestamp"]) == t_ns[k]  # timestamp = simulation time
        assert msg["parent_frame_id"] == "world" and msg["child_frame_id"] == frames[j]
        if frames[j] == "fingertip":
            tr = msg["translation"]
            np.testing.assert_allclose([tr["x"], tr["y"], tr["z"]][:rec["fingertip"].shape[1]], rec["fingertip"][k])
    for k, (schema, log, pub, msg) in enumerate(scene):
        assert schema.name == "foxglove.SceneUpdate"
        v_sc.validate(msg)
        assert log == pub == t_ns[k]
        ents = {e["id"]: e for e in msg["entities"]}
        assert all(_ns(e["timestamp"]) == t_ns[k] for e in ents.values())
        assert {"fingertip", "target"} <= set(ents) and (("path" in ents) == (k == 0))
        p = ents["target"]["spheres"][0]["pose"]["position"]
        np.testing.assert_allclose([p["x"], p["y"], p["z"]][:rec["target"].shape[1]], rec["target"][k])
    path = {e["id"]: e for e in scene[0][3]["entities"]}["path"]["lines"][0]["points"]
    assert len(path) == T
    return tf


@pytest.fixture(scope="module")
def toy_setup():
    from motorlab.plants.toy import ToyPlant
    from motorlab.stages.identify import avm_table

    plant = ToyPlant()
    avm = avm_table(plant=plant, n_locations=20, dt=0.003, rng=np.random.default_rng(0))
    return plant, avm


def test_toy_rollout_has_foxglove_channels(toy_setup):
    plant, avm = toy_setup
    c = HierarchicalController(avm="fixed", kp=50.0, kd=1.0).attach(avm_table=avm)
    tr = CircleTask(radius=0.01, centre=[0.01, 0, 0], period=1.0, laps=0.25, hold=0.0).trajectory()
    rec = rollout(plant, c, tr, start="reset")
    assert "body_pos" not in rec  # no MuJoCo bodies: the fingertip frame only
    _check(rec, [])


class _Constant:
    """A controller that holds one activation (the rollout and the MuJoCo finger are real)."""

    def __init__(self, u):
        self.u = np.asarray(u, float)

    def compute(self, q, qd, q_ref, qd_ref, u_prev):
        from motorlab.controllers.hierarchical import ControlStep

        z = np.zeros_like(q)
        return ControlStep(u=self.u, v=z, v_b=z, v_p=z, kp=0.0, kd=0.0, R=np.zeros((len(q), len(self.u))))


def test_mujoco_finger_rollout_has_a_frame_per_body():

    from motorlab.plants.mjcf import MjcfPlant

    plant = MjcfPlant(model="plants/finger/scene.xml", site="fingertip", keyframe="home")
    lo, hi = plant.activation_bounds()
    tr = CircleTask(radius=0.005, centre=list(plant.config()), period=0.5, laps=0.25, hold=0.0).trajectory()
    rec = rollout(plant, _Constant(lo + 0.3 * (hi - lo)), tr, start="reset")
    m = plant.mj_model
    bodies = [m.body(i).name for i in range(1, m.nbody)]
    assert rec["body_names"] == bodies and len(bodies) >= 4
    tf = _check(rec, bodies)
    # each body's transform is its MuJoCo world pose at that step: replay and compare
    plant.reset()
    d = plant.mj_data
    moved = False
    for k in range(3):
        for j, b in enumerate(bodies):
            msg = tf[k * (len(bodies) + 1) + j][3]
            tr_, rot = msg["translation"], msg["rotation"]
            np.testing.assert_allclose([tr_["x"], tr_["y"], tr_["z"]], d.xpos[j + 1], atol=1e-12)
            np.testing.assert_allclose([rot["w"], rot["x"], rot["y"], rot["z"]], d.xquat[j + 1], atol=1e-12)
        before = d.xpos.copy()
        plant.step(rec["activation"][k], rec["dt"])
        moved |= not np.allclose(before, d.xpos)
    assert moved

"""Dynamics checkpoints round-trip, and a mismatched one fails with a clear message."""

import pytest
import torch

from rope_learning.dynamics.models import (
    CHECKPOINT_KIND,
    build_dynamics_model,
    dynamics_config,
    load_dynamics,
)
from rope_learning.training.checkpoints import CheckpointError, save_checkpoint

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


def inputs():
    s = torch.linspace(-0.4, 0.4, 65)
    points = torch.stack([s, 0.1 * torch.sin(6 * s)], 1)[None].repeat(2, 1, 1)
    return points, torch.tensor([4, 40]), torch.tensor([[0.02, 0.01], [-0.01, 0.0]])


@pytest.mark.parametrize("model", ["bilstm", "mlp", "chain_graph"])
def test_round_trip_gives_the_same_predictions(tmp_path, model):
    config = dynamics_config(model, "cpu" if model == "bilstm" else None)
    net = build_dynamics_model(config)
    save_checkpoint(tmp_path / "m.pt", CHECKPOINT_KIND, config, net, {"val": 1.0})
    loaded, payload = load_dynamics(tmp_path / "m.pt")
    assert payload["metrics"] == {"val": 1.0} and payload["config"] == config
    with torch.no_grad():
        torch.testing.assert_close(loaded(*inputs()), net(*inputs()))


def test_weights_that_do_not_fit_the_config_are_named(tmp_path):
    small = dynamics_config("bilstm", "cpu", hidden=8)
    net = build_dynamics_model(small)
    save_checkpoint(tmp_path / "m.pt", CHECKPOINT_KIND, dynamics_config("bilstm", "cpu"), net)
    with pytest.raises(
        CheckpointError, match=r"wrong shape w_ih \(1, 10, 32\) \(expected \(1, 10, 128\)\)"
    ):
        load_dynamics(tmp_path / "m.pt")


def test_unknown_config_field_kind_and_file_are_clear(tmp_path):
    config = dynamics_config("mlp")
    net = build_dynamics_model(config)
    save_checkpoint(tmp_path / "a.pt", CHECKPOINT_KIND, {**config, "dropout": 0.1}, net)
    with pytest.raises(CheckpointError, match=r"unknown field\(s\) \['dropout'\] for model 'mlp'"):
        load_dynamics(tmp_path / "a.pt")
    save_checkpoint(tmp_path / "b.pt", "perception", config, net)
    with pytest.raises(CheckpointError, match="kind is 'perception', expected 'dynamics'"):
        load_dynamics(tmp_path / "b.pt")
    with pytest.raises(CheckpointError, match="does not exist"):
        load_dynamics(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_dynamics(tmp_path / "junk.pt")


def test_config_errors_name_the_value():
    with pytest.raises(ValueError, match="model is 'gru'"):
        dynamics_config("gru")
    with pytest.raises(ValueError, match="preset is 'huge'"):
        dynamics_config("bilstm", "huge")

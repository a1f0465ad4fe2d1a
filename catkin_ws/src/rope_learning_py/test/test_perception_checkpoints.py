"""Perception checkpoints: saving and loading with clear errors, config errors, backbone weights,
batch-norm recalibration and export."""

import pytest
import torch

from rope_learning.perception.inference import (
    CHECKPOINT_KIND,
    load_perception_model,
)
from rope_learning.perception.model import (
    PerceptionNet,
    load_backbone_weights,
    perception_config,
)
from rope_learning.training.checkpoints import CheckpointError, save_checkpoint

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)

TINY = {
    "widths": [4, 4, 4, 4, 4],
    "coarse_hidden": [16],
    "refine_hidden": [8],
    "direct_hidden": [16],
}


def test_checkpoint_round_trip_and_clear_errors(tmp_path):
    config = perception_config("coarse_to_fine", "cpu", **TINY)
    model = PerceptionNet(config).eval()
    path = tmp_path / "p.pt"
    save_checkpoint(path, CHECKPOINT_KIND, config, model, {"rms_m": 0.1})
    loaded, payload = load_perception_model(path)
    image = torch.randn(2, 3, 224, 224)
    torch.testing.assert_close(loaded(image), model(image))
    assert payload["metrics"]["rms_m"] == 0.1
    # The same weights under another config (direct head): the missing tensors are named.
    other = dict(config, kind="direct")
    save_checkpoint(tmp_path / "bad.pt", CHECKPOINT_KIND, other, model)
    with pytest.raises(CheckpointError, match="direct_head"):
        load_perception_model(tmp_path / "bad.pt")
    wider = dict(config, widths=[4, 4, 4, 4, 8])
    save_checkpoint(tmp_path / "wide.pt", CHECKPOINT_KIND, wider, model)
    with pytest.raises(CheckpointError, match="shape"):
        load_perception_model(tmp_path / "wide.pt")
    save_checkpoint(tmp_path / "dyn.pt", "dynamics", config, model)
    with pytest.raises(CheckpointError, match="kind is 'dynamics'"):
        load_perception_model(tmp_path / "dyn.pt")
    save_checkpoint(tmp_path / "key.pt", CHECKPOINT_KIND, dict(config, colour="red"), model)
    with pytest.raises(CheckpointError, match="colour"):
        load_perception_model(tmp_path / "key.pt")


def test_config_errors_name_the_value():
    with pytest.raises(ValueError, match="'huge'"):
        perception_config("coarse_to_fine", "huge")
    with pytest.raises(ValueError, match="'pointy'"):
        perception_config("pointy", "cpu")


def test_backbone_weights_load_and_freeze(tmp_path):
    config = perception_config("direct", "cpu", **TINY, freeze_backbone=True)
    source = PerceptionNet(config)
    torch.save(source.backbone.state_dict(), tmp_path / "backbone.pt")
    model = PerceptionNet(config)
    keys = load_backbone_weights(model, str(tmp_path / "backbone.pt"))
    assert "stem.0.weight" in keys
    torch.testing.assert_close(model.backbone.stem[0].weight, source.backbone.stem[0].weight)
    assert not any(p.requires_grad for p in model.backbone.parameters())
    assert all(p.requires_grad for p in model.direct_head.parameters())
    model.train()
    assert not model.backbone.training  # frozen batch-norm statistics stay as loaded
    # VGG16-style keys map onto the convolutions in order; a count mismatch is refused.
    vgg = {f"features.{i}.weight": torch.zeros(1) for i in (0, 2)}
    torch.save(vgg, tmp_path / "vgg.pt")
    with pytest.raises(ValueError, match="2 convolutions, this backbone has 6"):
        load_backbone_weights(model, str(tmp_path / "vgg.pt"))


def test_batch_norm_recalibration_makes_eval_mode_match_batch_statistics():
    from rope_learning.perception.training import recalibrate_batch_norm

    torch.manual_seed(0)
    model = PerceptionNet(perception_config("direct", "cpu", **TINY))
    images = (torch.rand(16, 224, 224, 3) * 255).to(torch.uint8)
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.fill_(3.0)  # stale statistics, as after fast-moving training
            m.running_var.fill_(0.01)
    from rope_learning.perception.model import normalize_images

    batch = normalize_images(images)
    with torch.no_grad():
        model.train()
        with_batch_stats = model(batch)
        model.eval()
        stale = model(batch)
        recalibrate_batch_norm(model, images, batch_size=16, batches=1)
        assert not model.training
        recalibrated = model(batch)
    assert (stale - with_batch_stats).abs().max() > 1e-2
    # (running variances are unbiased, batch ones biased: agreement to a fraction of 1e-3)
    torch.testing.assert_close(recalibrated, with_batch_stats, atol=2e-3, rtol=0)


def test_export_drops_the_optimizer_and_keeps_a_loadable_model(tmp_path):
    from rope_learning.training.checkpoints import export_checkpoint

    config = perception_config("direct", "cpu", **TINY)
    model = PerceptionNet(config).eval()
    optimizer = torch.optim.Adam(model.parameters())
    save_checkpoint(
        tmp_path / "run.pt",
        CHECKPOINT_KIND,
        config,
        model,
        {"rms_m": 0.2},
        extra={"optimizer": optimizer.state_dict(), "epoch": 3},
    )
    export_checkpoint(tmp_path / "run.pt", tmp_path / "ship.pt", CHECKPOINT_KIND)
    shipped = torch.load(tmp_path / "ship.pt", weights_only=True)
    assert "optimizer" not in shipped and shipped["epoch"] == 3
    loaded, _ = load_perception_model(tmp_path / "ship.pt")
    image = torch.randn(1, 3, 224, 224)
    torch.testing.assert_close(loaded(image), model(image))
    with pytest.raises(CheckpointError, match="kind is 'perception'"):
        export_checkpoint(tmp_path / "run.pt", tmp_path / "x.pt", "dynamics")

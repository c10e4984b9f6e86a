import json

import pytest
import torch

from humanscene.cli import main
from humanscene.config import HumanTrainConfig, apply_overrides
from humanscene.constants import CONTACT_SEGMENTS
from humanscene.data.frames import HumanFrames, collate_people
from humanscene.errors import InputError
from humanscene.graph import degree_histogram, frame_graphs
from humanscene.models.checkpoints import load_human_net
from humanscene.train.adversarial import generator_term
from humanscene.train.human import HumanModule, crop_keypoints, run_train_human

TINY = [
    "model.backbone=resnet18",
    "model.crop_size=64",
    "model.object_backbone=resnet18",
    "model.object_crop_size=32",
    "model.hidden=64",
    "precision=32",
    "batch_size=3",
]


@pytest.fixture(scope="module")
def frames(synth_root, anny_body):
    return HumanFrames(synth_root, "all", anny_body)


def tiny(*extra) -> HumanTrainConfig:
    return apply_overrides(HumanTrainConfig(), [*TINY, *extra])


@pytest.mark.parametrize(
    "extra", [[], ["loss_frame=body", "lambda_translation=1"]], ids=["paper", "ours"]
)
def test_a_few_steps_on_one_batch_lower_the_loss(frames, anny_body, extra):
    torch.manual_seed(0)
    module = HumanModule(tiny("model.dropout=0", *extra), anny_body)
    batch = collate_people([frames[i] for i in range(3)])
    optimizer = torch.optim.Adam(module.net.parameters(), lr=module.config.lr)
    module.net.train()
    losses = []
    for _ in range(6):
        loss, _, _ = module.human_loss(batch, batch.person_boxes)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert losses[-1] < 0.8 * losses[0], losses


def test_the_physical_terms_join_the_loss_only_when_weighted(frames, anny_body):
    """The untrained body sits anywhere in the room: with the physical
    weights its penetration or gaps enter the loss; without, they are zero."""
    batch = collate_people([frames[i] for i in range(3)])
    torch.manual_seed(0)
    plain = HumanModule(tiny("model.dropout=0"), anny_body).eval()
    physical = HumanModule(
        tiny("model.dropout=0", "lambda_penetration=100", "lambda_touch=10"), anny_body
    ).eval()
    physical.net.load_state_dict(plain.net.state_dict())
    loss, _, terms = plain.human_loss(batch, batch.person_boxes)
    more, _, found = physical.human_loss(batch, batch.person_boxes)
    assert terms.penetration == 0 and terms.touch == 0
    assert found.penetration + found.touch > 0
    extra = 60 * (100 * found.penetration + 10 * found.touch)
    assert more.item() == pytest.approx((loss + extra).item(), rel=1e-4)


def test_body_frame_terms_ignore_the_root_rotation(anny_body, rng):
    """The same body under two root rotations: camera-frame root-relative points
    differ, body-frame ones do not."""
    from humanscene.losses.human import body_frame, root_relative
    from humanscene.models.human_net import (
        CAMERA_FROM_BODY,
        HumanParams,
        camera_frame_body,
    )

    pose = torch.eye(3).repeat(2, 24, 1, 1)
    pose[:, 5] = torch.tensor([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # a bent knee
    pose[1, 0] = torch.linalg.qr(torch.randn(3, 3, generator=rng))[0]
    pose[1, 0] *= torch.det(pose[1, 0])  # a proper rotation
    params = HumanParams(pose, torch.full((2, 6), 0.5), torch.zeros(2, 3),
                         torch.tensor([[0.0, 0, 3], [0.5, 0, 4]]))  # fmt: skip
    vertices, joints = camera_frame_body(anny_body, params)
    assert not torch.allclose(*root_relative(vertices, joints), atol=1e-2)
    local = body_frame(vertices, joints, CAMERA_FROM_BODY @ pose[:, 0])
    assert torch.allclose(local[0], local[1], atol=1e-4)
    with pytest.raises(InputError, match="loss_frame"):
        HumanModule(tiny("loss_frame=world"), anny_body)


def test_adversarial_gradient_reaches_the_regressor(frames, anny_body):
    batch = collate_people([frames[i] for i in range(3)])
    objects = batch.objects
    graphs = frame_graphs(objects.gt, objects.frames, objects.categories, objects.human)
    module = HumanModule(tiny("gan=true"), anny_body, degree_histogram(graphs))
    assert module.discriminator is not None
    assert HumanModule(tiny(), anny_body).discriminator is None
    module.net.eval()
    _, vertices, _ = module.human_loss(batch, batch.person_boxes)
    real, fake = module.adversarial_graphs(vertices, batch)
    generator_term(module.discriminator, real, fake).backward()
    for decoder in module.net.decoders:
        assert decoder.weight.grad is not None and decoder.weight.grad.abs().sum() > 0
    assert module.net.trunk.stem[0].weight.grad.abs().sum() > 0


def test_crop_keypoints_map_the_crop_onto_minus_one_to_one():
    K = torch.tensor([[[100.0, 0, 50], [0, 100, 50], [0, 0, 1]]])
    crop = torch.tensor([[30.0, 30, 70, 70]])
    # points at depth 2 whose pixels are the crop's corners and centre
    pixels = torch.tensor([[30.0, 30], [70, 70], [50, 50]])
    points = torch.cat([(pixels - 50) / 100 * 2, torch.full((3, 1), 2.0)], dim=1)
    out = crop_keypoints(points[None], K, crop)
    assert torch.allclose(out[0], torch.tensor([[-1.0, -1], [1, 1], [0, 0]]))
    behind = crop_keypoints(torch.tensor([[[0.0, 0, -1]]]), K, crop)
    assert torch.isfinite(behind).all()  # depths clamp at 10 cm


def test_a_tiny_run_trains_saves_and_evaluates(synth_root, tmp_path):
    metrics = run_train_human(synth_root, tmp_path, tiny("epochs=1"), progress=False)
    assert metrics["epochs_run"] == 1 and metrics["people"] > 0
    assert metrics["mpjpe"] > 0 and 0 <= metrics["non_collision"] <= 1
    assert load_human_net(tmp_path / "humannet.pt").crop_size == 64
    assert "| all |" in (tmp_path / "metrics.md").read_text()


@pytest.mark.slow
def test_a_short_run_resumes_reloads_and_evaluates(synth_root, tmp_path, capsys):
    config = tiny("epochs=1", "gan=true")
    metrics = run_train_human(synth_root, tmp_path, config, progress=False)
    for key in ("mpjpe", "v2v", "pa_mpjpe", "pa_v2v", "non_collision", "contact"):
        assert key in metrics and metrics[key] >= 0
    assert 0 <= metrics["non_collision"] <= 1
    assert metrics["people"] == sum(
        row["count"] for row in metrics["per_interaction"].values()
    )
    resumed = run_train_human(
        synth_root, tmp_path, apply_overrides(config, ["epochs=2"]), resume=True,
        progress=False,
    )  # fmt: skip
    assert resumed["epochs_run"] == 2
    net = load_human_net(tmp_path / "humannet.pt")
    assert net.config.crop_size == 64 and net.crop_size == 64
    out = tmp_path / "eval"
    args = ["eval", "human", "--data", str(synth_root), "--split", "test"]
    assert (
        main([*args, "--ckpt", str(tmp_path / "humannet.pt"), "--out", str(out)]) == 0
    )
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["people"] == metrics["people"]
    assert "| all |" in capsys.readouterr().out
    with pytest.raises(InputError, match="not a HumanNet checkpoint"):
        load_human_net(tmp_path / "checkpoints" / "last.ckpt")


@pytest.mark.slow  # two training runs
def test_the_contact_head_trains_alone_on_a_fixed_network(synth_root, tmp_path):
    base = tmp_path / "base"
    run_train_human(synth_root, base, tiny("epochs=1"), progress=False)
    config = tiny("epochs=1", "model.contact_head=true", "train_only=contact",
                  f"init={base / 'humannet.pt'}")  # fmt: skip
    metrics = run_train_human(synth_root, tmp_path / "head", config, progress=False)
    start = load_human_net(base / "humannet.pt").state_dict()
    trained = load_human_net(tmp_path / "head" / "humannet.pt")
    for name, value in trained.state_dict().items():
        if name.startswith("contact."):
            continue
        assert torch.equal(value, start[name]), name  # batch norm's statistics too
    assert 0 <= metrics["contact_head"]["f1"] <= 1
    assert set(metrics["contact_head"]["per_segment"]) == set(CONTACT_SEGMENTS)
    with pytest.raises(InputError, match="needs model.contact_head=true"):
        HumanModule(tiny("train_only=contact"), None)

import json

import pytest
import torch

from humanscene.cli import main
from humanscene.config import ObjectTrainConfig, apply_overrides
from humanscene.data.frames import ObjectFrames, collate_objects
from humanscene.errors import InputError
from humanscene.graph import degree_histogram, frame_graphs
from humanscene.models.checkpoints import load_object_net
from humanscene.models.object_net import object_net_inputs
from humanscene.train.adversarial import generator_term
from humanscene.train.object import ObjectModule, run_train_object

TINY = [
    "model.backbone=resnet18",
    "model.crop_size=64",
    "precision=32",
    "batch_size=3",
]


@pytest.fixture(scope="module")
def frames(synth_root, anny_body):
    return ObjectFrames(synth_root, "all", anny_body)


def tiny(*extra) -> ObjectTrainConfig:
    return apply_overrides(ObjectTrainConfig(), [*TINY, *extra])


def test_a_few_steps_on_one_batch_lower_the_loss(frames):
    torch.manual_seed(0)
    # no dropout: every step sees the same loss function (batch norm in train mode)
    module = ObjectModule(tiny("model.mask=true", "model.dropout=0"))
    batch = collate_objects([frames[i] for i in range(3)])
    optimizer = torch.optim.Adam(module.net.parameters(), lr=1e-4)  # the paper's
    module.net.train()
    losses = []
    for _ in range(5):
        loss, _, _ = module.object_loss(batch, batch.boxes2d)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss))
    assert losses[-1] < 0.8 * losses[0], losses


def test_mask_switch_feeds_occlusion_masks(frames):
    batch = collate_objects([frames[0]])
    plain, masked = ObjectModule(tiny()), ObjectModule(tiny("model.mask=true"))
    args = batch.images, batch.boxes2d, batch.frames, batch.occlusion
    assert object_net_inputs(plain.net, *args)[1] is None
    masks = object_net_inputs(masked.net, *args)[1]
    assert masks.shape == (len(batch.boxes2d), 1, 64, 64) and masks.max() > 0
    assert plain.net.mask_encoder is None and masked.net.mask_encoder is not None


def test_a_share_of_training_masks_become_the_box_minus_the_person(frames):
    """box_mask_share=1: every mask is its (jittered) box minus the person, as
    inference gives an object without a mask; 0: the true masks stay."""
    from humanscene.data.crops import box_masks

    batch = collate_objects([frames[i] for i in range(2)])
    height, width = batch.occlusion.shape[-2:]
    everything = ObjectModule(tiny("model.mask=true", "box_mask_share=1"))
    boxes2d = everything.jittered(batch.boxes2d, batch.images)
    masks = everything.training_occlusion(batch, boxes2d)
    person = batch.person_masks[batch.frames]
    assert torch.equal(masks, box_masks(boxes2d, height, width) & ~person)
    assert person.any() and not (masks & person).any()
    assert not torch.equal(masks, batch.occlusion)
    none = ObjectModule(tiny("model.mask=true"))
    assert none.training_occlusion(batch, boxes2d) is batch.occlusion
    half = ObjectModule(tiny("model.mask=true", "box_mask_share=0.5"))
    mixed = half.training_occlusion(batch, boxes2d)
    boxed = (mixed == masks).flatten(1).all(1)
    true = (mixed == batch.occlusion).flatten(1).all(1)
    assert (boxed | true).all()


def test_evaluation_with_box_masks_gives_the_network_boxes_minus_the_person(frames):
    """masks="box" changes a masked network's boxes, not an unmasked one's;
    an unknown protocol is refused."""
    from humanscene.evaluate import evaluate_object_net, predict_boxes

    batch = collate_objects([frames[i] for i in range(2)])
    torch.manual_seed(0)
    masked = ObjectModule(tiny("model.mask=true")).net.eval()
    plain = ObjectModule(tiny()).net.eval()
    true, boxed = (predict_boxes(masked, batch, m).center for m in ("true", "box"))
    assert not torch.allclose(true, boxed)
    same = (predict_boxes(plain, batch, m).center for m in ("true", "box"))
    assert torch.equal(*same)
    with pytest.raises(InputError, match="masks must be one of"):
        evaluate_object_net(plain, frames, masks="amodal")


def test_the_box_terms_join_the_loss_only_when_weighted(frames):
    batch = collate_objects([frames[i] for i in range(3)])
    torch.manual_seed(0)
    plain = ObjectModule(tiny()).eval()
    physical = ObjectModule(tiny("lambda_overlap=10", "lambda_floor=10")).eval()
    physical.net.load_state_dict(plain.net.state_dict())
    loss, _, terms = plain.object_loss(batch, batch.boxes2d)
    more, _, found = physical.object_loss(batch, batch.boxes2d)
    assert terms.overlap == 0 and terms.floor == 0 and found.floor > 0
    extra = 100 * (10 * found.overlap + 10 * found.floor)
    assert more.item() == pytest.approx((loss + extra).item(), rel=1e-4)


def test_gan_switch_adds_a_generator_gradient(frames):
    batch = collate_objects([frames[i] for i in range(3)])
    graphs = frame_graphs(batch.gt, batch.frames, batch.categories, batch.human)
    with_gan = ObjectModule(tiny("gan=true"), deg=degree_histogram(graphs))
    assert (
        with_gan.discriminator is not None
        and ObjectModule(tiny()).discriminator is None
    )
    with_gan.net.eval()  # no dropout: the same object loss twice
    loss, pred, _ = with_gan.object_loss(batch, batch.boxes2d)
    loss.backward(retain_graph=True)
    plain_grad = with_gan.net.size_head[-1].weight.grad.clone()
    with_gan.net.zero_grad()
    real, fake = with_gan.adversarial_graphs(pred, batch, batch.boxes2d)
    (loss + generator_term(with_gan.discriminator, real, fake)).backward()
    assert not torch.allclose(with_gan.net.size_head[-1].weight.grad, plain_grad)


def test_a_tiny_run_trains_saves_and_evaluates(synth_root, tmp_path):
    metrics = run_train_object(synth_root, tmp_path, tiny("epochs=1"), progress=False)
    assert metrics["epochs_run"] == 1 and metrics["objects"] > 0
    assert 0 <= metrics["iou3d"] <= 1 and metrics["people"] == 0
    assert load_object_net(tmp_path / "objectnet.pt").crop_size == 64
    assert (tmp_path / "checkpoints" / "last.ckpt").exists()


@pytest.mark.slow
def test_a_short_run_resumes_and_reloads(synth_root, tmp_path, capsys):
    config = tiny("epochs=1", "gan=true", "model.mask=true", "schedule=cosine")
    metrics = run_train_object(synth_root, tmp_path, config, progress=False)
    for key in (
        "iou3d",
        "iou_bev",
        "iou_2d",
        "per_category",
        "size_error",
        "yaw_error",
        "center_error",
    ):
        assert key in metrics
    assert 0 <= metrics["iou3d"] <= 1 and metrics["objects"] > 0
    assert (tmp_path / "checkpoints" / "last.ckpt").exists()
    assert (
        json.loads((tmp_path / "metrics.json").read_text())["objects"]
        == metrics["objects"]
    )
    resumed = run_train_object(
        synth_root,
        tmp_path,
        apply_overrides(config, ["epochs=2"]),
        resume=True,
        progress=False,
    )
    assert resumed["epochs_run"] == 2
    net = load_object_net(tmp_path / "objectnet.pt")
    assert net.config.mask and net.config.crop_size == 64
    out = tmp_path / "eval"
    assert (
        main(
            [
                "eval",
                "object",
                "--data",
                str(synth_root),
                "--split",
                "test",
                "--ckpt",
                str(tmp_path / "objectnet.pt"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert (
        json.loads((out / "metrics.json").read_text())["objects"] == metrics["objects"]
    )
    assert "| all |" in capsys.readouterr().out
    boxed = tmp_path / "eval_box"
    command = ["eval", "object", "--data", str(synth_root), "--split", "test",
               "--ckpt", str(tmp_path / "objectnet.pt"), "--masks", "box",
               "--out", str(boxed)]  # fmt: skip
    assert main(command) == 0
    assert json.loads((boxed / "metrics.json").read_text())["masks"] == "box"


def test_bad_inputs_give_clear_errors(synth_root, tmp_path, capsys):
    with pytest.raises(InputError, match="nothing to resume"):
        run_train_object(
            synth_root, tmp_path / "new", tiny(), resume=True, progress=False
        )
    (tmp_path / "junk.pt").write_bytes(b"x")
    with pytest.raises(InputError, match="not a readable checkpoint"):
        load_object_net(tmp_path / "junk.pt")
    # without --ckpt: the shipped weights
    out = tmp_path / "shipped"
    assert main(["eval", "object", "--data", str(synth_root), "--out", str(out)]) == 0
    assert 0 <= json.loads((out / "metrics.json").read_text())["iou3d"] <= 1

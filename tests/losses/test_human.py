import math

import pytest
import torch

from humanscene.geometry import rotation_z
from humanscene.losses.human import body_frame, human_loss_terms, root_relative


def bodies(rng, batch=2, vertices=5):
    joints = torch.randn(batch, 24, 3, generator=rng)
    points = torch.randn(batch, vertices, 3, generator=rng)
    pose = rotation_z(torch.rand(batch, 24, generator=rng))
    return points, joints, pose


def terms_for(pred, truth, **extra):
    (pv, pj, pp), (tv, tj, tp) = pred, truth
    keypoints = torch.zeros(len(pv), 24, 2)
    return human_loss_terms(
        pv, pj, pp, torch.full((len(pv), 6), 0.5), keypoints,
        tv, tj, tp, torch.full((len(pv), 6), 0.5), keypoints,
        pj[:, 0], tj[:, 0], **extra,
    )  # fmt: skip


def test_a_perfect_prediction_costs_nothing(rng):
    truth = bodies(rng)
    terms = terms_for(truth, truth)
    for name, value in vars(terms).items():
        assert float(value) == 0.0, name


def test_a_shifted_body_costs_only_its_translation(rng):
    """Root-relative 3D terms ignore where the body is; the translation term
    is the mean absolute shift (L1, metres)."""
    truth = bodies(rng)
    shift = torch.tensor([0.3, -0.6, 0.9])
    pred = (truth[0] + shift, truth[1] + shift, truth[2])
    terms = terms_for(pred, truth)
    assert float(terms.vertices) == pytest.approx(0.0, abs=1e-10)
    assert float(terms.joints3d) == pytest.approx(0.0, abs=1e-10)
    assert float(terms.translation) == pytest.approx(0.6)


def test_pose_and_shape_terms_hand_computed(rng):
    truth = bodies(rng, batch=1)
    pose = truth[2].clone()
    pose[0, 3] += torch.eye(3)  # one joint off by I: 3 of the 24 * 9 entries by 1
    terms = terms_for((truth[0], truth[1], pose), truth)
    assert float(terms.pose) == pytest.approx(3 / (24 * 9))
    shapes = human_loss_terms(
        *truth[:3], torch.zeros(1, 6), torch.zeros(1, 24, 2),
        *truth, torch.ones(1, 6), torch.ones(1, 24, 2),
        truth[1][:, 0], truth[1][:, 0],
    )  # fmt: skip
    assert float(shapes.shape) == 1.0 and float(shapes.keypoints2d) == 1.0


def test_heading_term_is_the_cross_entropy_of_the_bins(rng):
    truth = bodies(rng)
    logits = torch.zeros(2, 12)
    terms = terms_for(
        truth, truth, heading_logits=logits, gt_heading=torch.tensor([0, 5])
    )
    assert float(terms.heading) == pytest.approx(math.log(12))
    assert float(terms_for(truth, truth, heading_logits=logits).heading) == 0.0


def test_contact_term_leaves_unknown_labels_out(rng):
    truth = bodies(rng)
    logits = torch.zeros(2, 7)
    labels = torch.full((2, 7), -1.0)
    labels[0, 0], labels[1, 3] = 1.0, 0.0
    terms = terms_for(truth, truth, contact_logits=logits, gt_contact=labels)
    assert float(terms.contact) == pytest.approx(math.log(2))  # two known, p = 0.5
    sure = torch.where(labels > 0, 20.0, -20.0)
    assert float(terms_for(truth, truth, contact_logits=sure, gt_contact=labels)
                 .contact) < 1e-6  # fmt: skip
    unknown = torch.full((2, 7), -1.0)
    assert float(terms_for(truth, truth, contact_logits=logits,
                           gt_contact=unknown).contact) == 0.0  # fmt: skip


def test_body_frame_undoes_the_root_rotation(rng):
    points, joints, _ = bodies(rng, batch=1)
    turn = rotation_z(torch.tensor([0.7]))
    turned_points = root_relative(points, joints) @ turn.transpose(1, 2)
    turned_joints = root_relative(joints, joints) @ turn.transpose(1, 2)
    local = body_frame(turned_points, turned_joints, turn)
    assert torch.allclose(local, root_relative(points, joints), atol=1e-6)


def test_keypoints_far_outside_the_crop_do_not_count():
    """A portrait's feet project metres below the crop: only the joints whose
    truth lies near the crop are compared, and wild predictions are clamped."""
    from humanscene.losses.human import keypoint_loss

    truth = torch.tensor([[[0.0, 0.0], [0.5, -0.5], [0.0, 9.0], [float("nan"), 0.0]]])
    pred = torch.tensor([[[1.0, 0.0], [0.5, -0.5], [0.0, -50.0], [0.0, 0.0]]])
    assert float(keypoint_loss(pred, truth)) == pytest.approx(1.0 / 4)
    wild = torch.tensor([[[100.0, 0.0], [0.5, -0.5], [0.0, 0.0], [0.0, 0.0]]])
    assert float(keypoint_loss(wild, truth)) == pytest.approx(16.0 / 4)
    assert float(keypoint_loss(pred, torch.full_like(truth, 5.0))) == 0.0

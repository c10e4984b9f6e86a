import math

import pytest
import torch

from humanscene.losses.object import object_loss_terms
from humanscene.models.object_boxes import BoxParams


def target(k=3) -> BoxParams:
    """Encoded ground truth: one-hot bins, a residual for every bin."""
    bins = torch.tensor([0, 2, 5])[:k]
    one_hot = torch.nn.functional.one_hot(bins, 6).float()
    return BoxParams(
        size_delta=torch.full((k, 3), 0.1),
        yaw_logits=one_hot,
        yaw_residual=torch.full((k, 6), 0.2),
        distance_logits=one_hot,
        distance_residual=torch.full((k, 6), -0.1),
        offset=torch.zeros(k, 2),
    )


def test_a_confident_exact_prediction_costs_almost_nothing():
    truth = target()
    pred = BoxParams(**{**vars(truth), "yaw_logits": 50 * truth.yaw_logits,
                        "distance_logits": 50 * truth.distance_logits})  # fmt: skip
    terms = object_loss_terms(pred, truth)
    for name, value in vars(terms).items():
        assert float(value) == pytest.approx(0.0, abs=1e-6), name


def test_uniform_logits_cost_log_six_and_only_the_true_bin_residual_counts():
    truth = target()
    wrong_elsewhere = truth.yaw_residual.clone() + 5.0
    rows = torch.arange(3)
    wrong_elsewhere[rows, truth.yaw_bin] = truth.yaw_residual[rows, truth.yaw_bin]
    pred = BoxParams(**{**vars(truth), "yaw_logits": torch.zeros(3, 6),
                        "yaw_residual": wrong_elsewhere})  # fmt: skip
    terms = object_loss_terms(pred, truth)
    assert float(terms.yaw_bin) == pytest.approx(math.log(6))
    assert float(terms.yaw_residual) == 0.0


def test_smooth_l1_on_sizes_and_offsets():
    truth = target()
    pred = BoxParams(**{**vars(truth), "size_delta": truth.size_delta + 0.5,
                        "offset": truth.offset + 2.0})  # fmt: skip
    terms = object_loss_terms(pred, truth)
    assert float(terms.size) == pytest.approx(0.5 * 0.5**2)  # quadratic below 1
    assert float(terms.offset) == pytest.approx(2.0 - 0.5)  # linear above 1

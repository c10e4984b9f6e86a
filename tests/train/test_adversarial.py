import pytest
import torch

from humanscene.errors import InputError
from humanscene.train.adversarial import network_schedule


def rates(schedule, total, warmup, steps):
    optimizer = torch.optim.Adam([torch.zeros(1, requires_grad=True)], lr=1.0)
    scheduler = network_schedule(optimizer, schedule, total, warmup)
    if scheduler is None:
        return None
    out = []
    for _ in range(steps):
        out.append(optimizer.param_groups[0]["lr"])
        optimizer.step()
        scheduler.step()
    return out


def test_schedules_warm_up_then_hold_or_decay():
    assert rates("constant", 100, 0, 3) is None
    assert rates("constant", 100, 4, 6) == pytest.approx([0.25, 0.5, 0.75, 1, 1, 1])
    cosine = rates("cosine", 10, 0, 11)
    assert cosine[0] == 1 and cosine[5] == pytest.approx(0.5) and cosine[10] == 0
    warm = rates("cosine", 10, 2, 3)
    assert warm[0] == pytest.approx(0.5) and warm[1] == pytest.approx(cosine[1])
    with pytest.raises(InputError, match="schedule"):
        rates("linear", 10, 0, 1)

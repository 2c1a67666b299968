"""The running average of trained weights: what it averages, and that it hands the weights back."""

from __future__ import annotations

import pytest
import torch
from flag_avatar.model.average import WeightAverage
from torch import nn


def test_the_average_follows_the_weights_and_is_applied_only_inside_the_block() -> None:
    layer = nn.Linear(2, 1)
    with torch.no_grad():
        layer.weight.zero_()
    avg = WeightAverage(list(layer.parameters()), decay=0.5)
    for value in (1.0, 2.0, 3.0):
        with torch.no_grad():
            layer.weight.fill_(value)
        avg.update()
    # The ramp (1 + n) / (10 + n) stays below 0.5 for three updates: 0.1818, 0.25, 0.3077.
    expected = 0.0
    for n, value in enumerate((1.0, 2.0, 3.0), start=1):
        d = min(0.5, (1 + n) / (10 + n))
        expected = d * expected + (1 - d) * value
    with avg.applied():
        assert torch.allclose(layer.weight, torch.full((1, 2), expected))
    assert torch.equal(layer.weight, torch.full((1, 2), 3.0))


def test_a_saved_average_restores_and_a_mismatched_one_is_refused() -> None:
    a, b = nn.Linear(3, 2), nn.Linear(3, 2)
    avg = WeightAverage(list(a.parameters()), decay=0.9)
    avg.update()
    other = WeightAverage(list(b.parameters()), decay=0.9)
    other.load_state_dict(avg.state_dict())
    other.copy_to_params()
    with avg.applied():
        for p, q in zip(a.parameters(), b.parameters(), strict=True):
            assert torch.equal(p, q)
    with pytest.raises(ValueError, match="does not match"):
        WeightAverage(list(nn.Linear(4, 2).parameters()), 0.9).load_state_dict(avg.state_dict())
    with pytest.raises(ValueError, match="decay"):
        WeightAverage(list(a.parameters()), 1.0)

"""An exponential moving average of trained weights, validated and kept in place of the last step's.

At the end of a cosine schedule that stops at 10 % of the base rate, the last step's weights still
wander (validation moves by ~0.3 mm between checks); their running mean does not.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from typing import Any

import torch
from torch import Tensor, nn


class WeightAverage:
    def __init__(self, params: list[nn.Parameter], decay: float) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"weight average: decay {decay} must lie in (0, 1)")
        self.params, self.decay = params, decay
        self.shadow: list[Tensor] = [p.detach().clone() for p in params]
        self.updates = 0

    @torch.no_grad()
    def update(self) -> None:
        """After each optimiser step. The effective decay ramps up, so early checks are not dominated by
        the initial weights."""
        self.updates += 1
        d = min(self.decay, (1.0 + self.updates) / (10.0 + self.updates))
        for s, p in zip(self.shadow, self.params, strict=True):
            s.lerp_(p.detach(), 1.0 - d)

    @torch.no_grad()
    def copy_to_params(self) -> None:
        for s, p in zip(self.shadow, self.params, strict=True):
            p.copy_(s)

    @contextmanager
    def applied(self) -> Iterator[None]:
        """The averaged weights in the model for the duration of the block, the trained ones after."""
        saved = [p.detach().clone() for p in self.params]
        self.copy_to_params()
        try:
            yield
        finally:
            with torch.no_grad():
                for s, p in zip(saved, self.params, strict=True):
                    p.copy_(s)

    def state_dict(self) -> dict[str, Any]:
        return {"decay": self.decay, "updates": self.updates, "shadow": [s.clone() for s in self.shadow]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        shadow = state["shadow"]
        if len(shadow) != len(self.shadow) or any(a.shape != b.shape for a, b in zip(shadow, self.shadow,
                                                                                       strict=True)):
            raise ValueError("weight average: the saved average does not match the trained parameters")
        self.decay, self.updates = float(state["decay"]), int(state["updates"])
        self.shadow = [s.to(p.device).clone() for s, p in zip(shadow, self.params, strict=True)]


def weight_average(params: list[nn.Parameter], decay: float) -> WeightAverage | None:
    """The average of `params` with `decay`; None for decay 0 (off)."""
    return WeightAverage(params, decay) if decay > 0 else None


def applied(average: WeightAverage | None) -> AbstractContextManager[None]:
    """`average.applied()`, or the trained weights as they are when there is no average."""
    return average.applied() if average is not None else nullcontext()

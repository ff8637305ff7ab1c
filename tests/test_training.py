"""The shared training loop: best-weight keeping and the weight average."""

from __future__ import annotations

import math

import pytest
import torch

from crossfusor.training import train_loop


def _run(ema: float, epochs: int = 2):
    """A one-weight model pulled towards 3.0; records the weight each loss call
    sees (the raw weights) and each validation sees."""
    torch.manual_seed(0)
    module = torch.nn.Linear(1, 1, bias=False)
    seen, validated = [], []

    def loss_fn(batch, gen):
        seen.append(module.weight.item())
        return ((module.weight - 3.0) ** 2).sum() + 0 * batch[0].sum()

    def validate():
        validated.append(module.weight.item())
        return -len(validated)  # every epoch "improves": the last one is kept

    data = (torch.zeros(8, 1),)
    train_loop(module, loss_fn, data, validate, epochs=epochs, batch_size=2, lr=0.1,
               weight_decay=0.0, progress=False, verbose=False, ema=ema)
    return module, seen, validated


def test_ema_validates_and_keeps_the_average_while_training_goes_on_raw():
    decay = 0.5
    module, seen, validated = _run(decay)
    steps = 4  # 8 rows, batch 2
    raw_after = seen[1:steps + 1]  # raw weight after each step of epoch 1
    ema = raw_after[0]
    for r in raw_after[1:]:
        ema = decay * ema + (1 - decay) * r
    assert validated[0] == pytest.approx(ema, abs=1e-6)
    assert validated[0] != pytest.approx(raw_after[-1], abs=1e-4)
    assert seen[steps] == pytest.approx(raw_after[-1])  # epoch 2 trains on the raw weights
    assert module.weight.item() == pytest.approx(validated[-1], abs=1e-6)


def test_without_ema_validation_sees_the_raw_weights():
    module, seen, validated = _run(0.0)
    assert validated[0] == pytest.approx(seen[4], abs=1e-6)
    assert module.weight.item() == pytest.approx(validated[-1], abs=1e-6)


def test_bad_ema_decay():
    with pytest.raises(ValueError, match="ema decay"):
        _run(1.0)


def test_cosine_schedule_falls_from_lr_to_zero_per_step():
    """Plain SGD on a constant gradient moves the weight by lr each step, so the
    steps taken are the schedule itself."""
    module = torch.nn.Linear(1, 1, bias=False)
    torch.nn.init.zeros_(module.weight)
    steps = []

    def loss_fn(batch, gen):
        steps.append(module.weight.item())
        return module.weight.sum() + 0 * batch[0].sum()

    opt = torch.optim.SGD(module.parameters(), lr=0.4)
    train_loop(module, loss_fn, (torch.zeros(8, 1),), lambda: 0.0, epochs=2, batch_size=2,
               lr=0.4, progress=False, verbose=False, optimizer=opt, lr_schedule="cosine")
    taken = -torch.diff(torch.tensor(steps)).numpy()  # 7 of the 8 steps
    expect = [0.4 * 0.5 * (1 + math.cos(math.pi * k / 8)) for k in range(7)]
    assert taken == pytest.approx(expect, abs=1e-6)


def test_bad_lr_schedule():
    with pytest.raises(ValueError, match="lr_schedule"):
        train_loop(torch.nn.Linear(1, 1), lambda b, g: 0, (torch.zeros(2, 1),), lambda: 0.0,
                   epochs=1, batch_size=2, lr=0.1, progress=False, lr_schedule="step")

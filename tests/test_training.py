"""The shared training loop: best-weight keeping, the schedule, the config."""

from __future__ import annotations

import math

import pytest
import torch

from crossfusor.errors import ConfigError, flag_error
from crossfusor.training import TrainConfig, train_loop


def _run():
    """Two epochs of a one-weight model pulled towards 3.0; records the weight each loss
    call sees and each validation sees."""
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
    config = TrainConfig(epochs=2, batch_size=2, lr=0.1, weight_decay=0.0)
    train_loop(module, loss_fn, data, validate, config, progress=False, verbose=False)
    return module, seen, validated


def test_validation_sees_the_weights_trained_so_far_and_the_best_are_kept():
    module, seen, validated = _run()
    assert validated[0] == pytest.approx(seen[4], abs=1e-6)  # after the 4 steps of epoch 1
    assert validated[0] != pytest.approx(seen[0], abs=1e-4)
    assert module.weight.item() == pytest.approx(validated[-1], abs=1e-6)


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
    train_loop(module, loss_fn, (torch.zeros(8, 1),), lambda: 0.0,
               TrainConfig(epochs=2, batch_size=2, lr=0.4, lr_schedule="cosine"),
               progress=False, verbose=False, optimizer=opt)
    taken = -torch.diff(torch.tensor(steps)).numpy()  # 7 of the 8 steps
    expect = [0.4 * 0.5 * (1 + math.cos(math.pi * k / 8)) for k in range(7)]
    assert taken == pytest.approx(expect, abs=1e-6)


def test_bad_lr_schedule():
    with pytest.raises(ConfigError, match="lr_schedule"):
        TrainConfig(lr_schedule="step")


@pytest.mark.parametrize("field, value", [("epochs", 0), ("batch_size", 2.5), ("patience", 0),
                                          ("lr", float("nan")), ("lr", -1e-3), ("val_samples", 0),
                                          ("weight_decay", -0.1)])
def test_bad_train_config_names_its_field_and_the_cli_flag(field, value):
    with pytest.raises(ConfigError) as info:
        TrainConfig(**{field: value})
    assert info.value.field == field and field in str(info.value)
    flag = "--" + field.replace("_", "-")
    assert str(flag_error(info.value)).startswith(flag + " must be ")
    assert str(flag_error(info.value, {field: "-x"})).startswith("-x must be ")


def test_train_config_round_trips_through_a_dict():
    config = TrainConfig(epochs=3, lr=3e-4, lr_schedule="cosine", patience=None, seed=7)
    assert TrainConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ConfigError, match="dropout"):
        TrainConfig.from_dict({**config.to_dict(), "dropout": 0.1})


def test_check_device_refuses_an_unknown_or_absent_device_naming_the_flag(monkeypatch):
    from crossfusor.training import check_device

    for ok in ("auto", "cpu"):
        check_device("--device", ok)
    with pytest.raises(ConfigError, match=r"^--device must be auto, cpu, cuda or cuda:N, got 'bogus'$"):
        check_device("--device", "bogus")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    for value in ("cuda", "cuda:0"):
        with pytest.raises(ConfigError, match=f"^--device {value}: CUDA is not available on this machine$"):
            check_device("--device", value)
    check_device("--device", "auto")  # falls back to the CPU
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    check_device("--device", "cuda:0")
    with pytest.raises(ConfigError, match="cuda:3: this machine has 1 CUDA device"):
        check_device("--device", "cuda:3")

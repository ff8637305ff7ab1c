"""Training: the loop every learned predictor shares (`loop`) and the command that trains
and saves a forecaster (`command`, run as ``train_predictor.py`` or ``crossfusor-train``)."""

from crossfusor.training.loop import (LR_SCHEDULES, TrainConfig, TrainLog, check_device, resolve_device,
                                      seed_everything, train_loop)

__all__ = ["LR_SCHEDULES", "TrainConfig", "TrainLog", "check_device", "resolve_device", "seed_everything",
           "train_loop"]

"""Baseline forecasters, each behind the `Predictor` interface."""

from crossfusor.baselines.gru import GRUConfig, PlainGRU
from crossfusor.baselines.idm import IDM
from crossfusor.baselines.kinematic import ConstantAcceleration, ConstantVelocity, KalmanCV
from crossfusor.baselines.lstm import LSTMConfig, VanillaLSTM

__all__ = ["IDM", "ConstantAcceleration", "ConstantVelocity", "GRUConfig", "KalmanCV",
           "LSTMConfig", "PlainGRU", "VanillaLSTM"]

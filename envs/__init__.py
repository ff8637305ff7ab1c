"""Gymnasium side: ``CrossfusorHighway-v0`` and the forecast observation wrapper.

    >>> import gymnasium as gym, envs
    >>> env = gym.make("CrossfusorHighway-v0")   # or gym.make("envs:CrossfusorHighway-v0")
"""

from envs.forecast import Forecaster, ForecastObservation
from envs.highway import ACCObservation, CrossfusorHighwayEnv
from envs.registration import ENV_ID, make_crossfusor_highway, register
from envs.reward import ACCReward

register()

__all__ = ["ACCObservation", "ACCReward", "CrossfusorHighwayEnv", "ENV_ID", "Forecaster", "ForecastObservation",
           "make_crossfusor_highway", "register"]

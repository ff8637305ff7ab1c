"""Gymnasium side: ``CrossfusorHighway-v0`` and the forecast observation wrapper.

    >>> import gymnasium as gym, envs
    >>> env = gym.make("CrossfusorHighway-v0")   # or gym.make("envs:CrossfusorHighway-v0")
    >>> env = gym.make("CrossfusorHighway-v0", forecast={"predictor": "cv"}, config={"duration": 60})
    >>> env = gym.make("CrossfusorHighway-v0", forecast=None)   # the plain ACC observation
"""

from envs.errors import ActionError, EnvConfigError
from envs.forecast import Forecaster, ForecastObservation
from envs.highway import ACCObservation, CrossfusorHighwayEnv
from envs.registration import ENV_ID, make_crossfusor_highway, register
from envs.reward import ACCReward
from envs.settings import ForecastSettings

register()

__all__ = ["ACCObservation", "ACCReward", "ActionError", "CrossfusorHighwayEnv", "ENV_ID", "EnvConfigError",
           "ForecastObservation", "ForecastSettings", "Forecaster", "make_crossfusor_highway", "register"]

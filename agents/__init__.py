"""Stable-Baselines3 side: the ACC agent that drives with Crossfusor's forecasts.

* `agents.config.AgentConfig`: how an agent was trained, saved beside it and read back.
* `agents.extractor.ForecastExtractor`: features extractor for the Dict observation.
* ``python -m agents.train_acc``: train SAC / TD3 / PPO with or without forecasts.
* ``python -m agents.evaluate``: ACC metrics with 95% intervals, any driver.
* ``python -m agents.reward_check``: scripted gaming drivers against the reward.
* ``python -m agents.demo``: the shipped agent beside the IDM ego (the main job).
* ``python -m agents.sensitivity``: what an agent reads, by permutation importance of its observation.
"""

"""Stable-Baselines3 side: the ACC agent that drives with Crossfusor's forecasts.

Not built yet (issue 5): the features extractor, ``python -m agents.train_acc``,
``python -m agents.evaluate`` and ``python -m agents.demo`` come with it.
"""

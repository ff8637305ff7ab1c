"""Agent zips read without running code from them.

An SB3 zip keeps its settings in a ``data`` JSON; what JSON cannot hold (the
policy class, the spaces, schedules, buffers) it stores as ``:serialized:``
cloudpickle entries, which SB3's own ``load`` unpickles, running whatever code
they carry. Here the algorithm is the one recorded beside the zip (its
`AgentConfig`'s ``algo``), every ``:serialized:`` entry is replaced through SB3's
``custom_objects`` by an object made here (`replacements`), and a zip holding
any other such entry is refused, naming it, before anything in it is unpickled.
The weights are then read by SB3 with ``torch.load(weights_only=True)``.

What is replaced is what the driving needs: the policy as `agents.train_acc`
builds it, the spaces of the env it was trained on; its training state (last
observations, buffers, schedules) is not restored, so a loaded agent drives
(``predict``) but does not continue training where it stopped.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

from gymnasium import spaces
from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

try:  # SB3 >= 2.6 has schedule classes (its older functions warn there)
    from stable_baselines3.common.utils import ConstantSchedule as constant_schedule
except ImportError:  # pragma: no cover - older SB3
    from stable_baselines3.common.utils import constant_fn as constant_schedule

from agents.config import AgentConfig
from agents.extractor import ForecastExtractor, StateExtractor
from agents.train_acc import ALGOS
from crossfusor.checkpoint import refusal
from crossfusor.errors import CheckpointError

SERIALIZED = ":serialized:"


def read_data(path: Path) -> dict[str, Any]:
    """The zip's ``data`` JSON as plain JSON (nothing unpickled).

    Raises:
        CheckpointError: when the file is not a zip or has no readable ``data``.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data").decode())
    except (zipfile.BadZipFile, KeyError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path}: not an SB3 agent zip with a data JSON "
                              f"({type(exc).__name__}: {str(exc)[:120]})") from None
    if not isinstance(data, dict):
        raise CheckpointError(f"{path}: its data JSON is not an object")
    return data


def serialized_keys(data: dict[str, Any]) -> list[str]:
    """The keys of `data` whose value SB3 would unpickle (a dict with ``:serialized:``)."""
    return [k for k, v in data.items() if isinstance(v, dict) and SERIALIZED in v]


def replacements(config: AgentConfig, data: dict[str, Any],
                 observation_space: spaces.Space, action_space: spaces.Space) -> dict[str, Any]:
    """The objects put in place of a zip's pickled entries (SB3's ``custom_objects``):
    the policy `agents.train_acc.build` makes for the recorded forecast and
    ``net_arch``, the given spaces, a constant learning-rate schedule at the
    recorded rate, and no training state."""
    plain = config.forecast == "none"
    policy = ALGOS[config.algo].policy_aliases["MlpPolicy" if plain else "MultiInputPolicy"]
    rate = data.get("learning_rate")
    return {
        "policy_class": policy,
        "policy_kwargs": {"net_arch": list(config.net_arch),
                          "features_extractor_class": StateExtractor if plain else ForecastExtractor},
        "observation_space": observation_space, "action_space": action_space,
        "lr_schedule": constant_schedule(float(rate) if isinstance(rate, (int, float)) else 0.0),
        "clip_range": constant_schedule(0.2), "clip_range_vf": None,
        "train_freq": TrainFreq(1, TrainFrequencyUnit.STEP),
        "replay_buffer_class": None, "rollout_buffer_class": None, "action_noise": None, "env": None,
        "_last_obs": None, "_last_original_obs": None, "_last_episode_starts": None,
        "ep_info_buffer": None, "ep_success_buffer": None,
    }


def load_agent_zip(path: str | Path, config: AgentConfig, observation_space: spaces.Space,
                   action_space: spaces.Space, device: str = "cpu"):
    """An SB3 agent from its zip, its pickled entries replaced (module docstring).

    Args:
        path: the zip.
        config: how it was trained (its algorithm, forecast and ``net_arch`` are read).
        observation_space, action_space: those of the env it was trained on.

    Raises:
        CheckpointError: for a file that is not an agent zip, holds a pickled
            entry not replaced here (naming it), weights that are not plain
            tensors, or weights that do not fit.
    """
    path = Path(path)
    algo = config.algo
    data = read_data(path)
    replaced = replacements(config, data, observation_space, action_space)
    foreign = [k for k in serialized_keys(data) if k not in replaced]
    if foreign:
        raise CheckpointError(f"{path}: refused: its data holds pickled entries that could run code and "
                              f"that this project does not replace: {', '.join(map(repr, foreign))}")
    try:
        return ALGOS[algo].load(path, device=device, custom_objects=replaced)
    except pickle.UnpicklingError as exc:
        raise CheckpointError(refusal(path, exc)) from None
    except (ValueError, RuntimeError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{path}: not a {algo.upper()} agent for this env's spaces "
                              f"({type(exc).__name__}: {str(exc).splitlines()[0][:200]})") from None

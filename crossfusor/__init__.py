"""Crossfusor: diffusion-based car-following trajectory prediction.

Data in SI units (m, m/s) throughout; feet only at the NGSIM edges.
"""

from crossfusor.data.loading import load_platoons
from crossfusor.data.platoon import Platoon, PlatoonSet, load_platoon_file, save_platoons
from crossfusor.data.windows import History, PlatoonWindows, make_windows, split_windows
from crossfusor.errors import CheckpointError, DataError
from crossfusor.predictor import Predictor

__all__ = ["CheckpointError", "DataError", "History", "Platoon", "PlatoonSet",
           "PlatoonWindows", "Predictor", "load_platoon_file", "load_platoons",
           "make_windows", "save_platoons", "split_windows"]
__version__ = "0.1.0"


def load_pretrained(device: str = "auto", which: str = "mixed", **kwargs):
    """A shipped forecaster: "mixed" (default, the env's), "ngsim" (NGSIM only, time-block
    split, causal speeds) or "regressor-ngsim" (its deterministic regressor); see
    `crossfusor.registry.SHIPPED`."""
    from crossfusor.registry import load_pretrained as _load

    return _load(device=device, which=which, **kwargs)

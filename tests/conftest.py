from __future__ import annotations

import os
from pathlib import Path

import pytest

NGSIM = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ngsim"
US101 = NGSIM / "us101-0750am-0805am-first65535rows.txt"
I80 = NGSIM / "i80-pairs"

needs_ngsim = pytest.mark.skipif(
    not NGSIM.is_dir(), reason=f"real NGSIM data folder {NGSIM} is absent"
)


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    """Every test run parses into its own cache, never the user's."""
    monkeypatch.setenv("CROSSFUSOR_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))
    os.environ.setdefault("TQDM_DISABLE", "1")


def pytest_configure(config):
    # One thread: these tiny networks run several times faster on 2 cores without
    # OpenMP contention (measured; see benchmarks/RESULTS.md).
    import torch

    torch.set_num_threads(1)

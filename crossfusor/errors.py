"""Errors raised on bad input, each naming the file, the line and the value."""

from __future__ import annotations


class DataError(ValueError):
    """Input data that cannot be read as asked: the message says where and why."""


class CheckpointError(ValueError):
    """A checkpoint file that is corrupt, of another kind, or built for another config."""


class ConfigError(ValueError):
    """A setting or flag outside what it allows: the message names it and the allowed values."""

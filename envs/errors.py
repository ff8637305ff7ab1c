"""Errors the envs raise on a bad setting or action, each naming it and what is allowed."""

from __future__ import annotations

from crossfusor.errors import ConfigError


class EnvConfigError(ConfigError):
    """An env or forecast setting that is unknown or outside what it allows: the
    message names the key, the value and the allowed values (or the nearest known key)."""


class ActionError(ValueError):
    """An action the env's action space does not hold (wrong shape, None, not finite)."""

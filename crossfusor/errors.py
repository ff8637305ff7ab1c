"""Errors raised on bad input, each naming the file, the line and the value."""

from __future__ import annotations


class DataError(ValueError):
    """Input data that cannot be read as asked: the message says where and why."""


class CheckpointError(ValueError):
    """A checkpoint file that is corrupt, of another kind, or built for another config."""


class ConfigError(ValueError):
    """A setting or flag outside what it allows: the message names it and the allowed values.

    `field`, where given, is the config attribute at fault, so that a CLI can name the flag
    that set it (`flag_error`)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


def flag_error(exc: ConfigError, flags: dict[str, str] | None = None) -> ConfigError:
    """`exc` re-worded for a command line, the field named by its flag ("batch_size must be
    ..." becomes "--batch-size must be ..."). The flag is `flags[field]`, or the field's
    name with dashes."""
    if exc.field is None:
        return exc
    flag = (flags or {}).get(exc.field, "--" + exc.field.replace("_", "-"))
    text = str(exc)
    text = flag + text[len(exc.field):] if text.startswith(exc.field + " ") else f"{flag}: {text}"
    return ConfigError(text, field=exc.field)

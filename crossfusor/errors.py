"""Errors raised on bad input, each naming the file, the line and the value."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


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


def check_writable(flag: str, path: str | os.PathLike | None) -> None:
    """Refuse an output path that cannot be written, before any work is done: the nearest
    existing folder above it must take a file (the folders between are made later).

    Raises:
        ConfigError: naming the flag and the path.
    """
    if path is None or str(path) == "":
        return
    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"{flag} {target}: is a folder, not a file")
    parent = target.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    try:  # a probe file, gone when closed: access bits say nothing for root or a read-only mount
        if not parent.is_dir():
            raise OSError(f"{parent} is not a folder")
        tempfile.TemporaryFile(dir=parent).close()
    except OSError as exc:
        raise ConfigError(f"{flag} {target}: cannot write under {parent} ({exc.strerror or exc})") from None

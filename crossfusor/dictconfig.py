"""What the frozen dataclass configs share: a plain dict out, and back in with unknown keys
refused by name (a checkpoint or JSON file written by another build says so); and the parser of
a flag's bin edges."""

from __future__ import annotations

import math
from dataclasses import asdict, fields
from typing import Any, TypeVar

from crossfusor.errors import ConfigError

C = TypeVar("C", bound="DictConfig")


class DictConfig:
    """Mixin for `@dataclass(frozen=True)` configs."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls: type[C], d: dict[str, Any]) -> C:
        """Raises ConfigError naming any key this build does not know."""
        unknown = set(d) - {f.name for f in fields(cls)}  # type: ignore[arg-type]
        if unknown:
            raise ConfigError(f"unknown {cls.__name__} key(s): {', '.join(sorted(unknown))}")
        return cls(**d)


def parse_rising(flag: str, spec: str) -> tuple[float, ...]:
    """'' or 'E[,E...]', rising numbers >= 0 (bin edges) -> the numbers.

    Raises:
        ConfigError: naming `flag` and the spec.
    """
    if not spec:
        return ()
    try:
        edges = tuple(float(e) for e in spec.split(","))
    except ValueError:
        raise ConfigError(f"{flag}: {spec!r} is not a list of numbers") from None
    if any(not math.isfinite(e) or e < 0 for e in edges) or list(edges) != sorted(set(edges)):
        raise ConfigError(f"{flag}: {spec!r} must be rising numbers >= 0")
    return edges

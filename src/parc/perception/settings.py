"""A perception stage's settings read from a mapping (a config file's section, a CLI option).

:func:`settings_from_dict` builds one of the frozen settings dataclasses (:class:`~parc.perception.affordance.
AffordanceModel`, :class:`~parc.perception.segmentation.SegmenterConfig`) from a mapping whose keys are its
fields; a key that is not a field is reported by name with the fields that exist, a value that is not a mapping
by its type.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from typing import Any, TypeVar

from parc.errors import ConfigError

__all__ = ["settings_from_dict"]

T = TypeVar("T")


def settings_from_dict(cls: type[T], d: Mapping[str, Any], where: str) -> T:
    """``cls(**d)`` for a dataclass ``cls`` whose every field has a default; ``where`` names ``d`` in errors."""
    if not isinstance(d, Mapping):
        msg = f"{where}: expected a mapping, found {type(d).__name__}"
        raise ConfigError(msg)
    allowed = set(asdict(cls()))  # type: ignore[call-overload]
    extra = sorted(set(d) - allowed)
    if extra:
        msg = f"{where}: unknown keys {extra}; expected some of {sorted(allowed)}"
        raise ConfigError(msg)
    return cls(**d)

"""Sub-config coercion shared by the device configs (``hal.sim.config``, ``hal.real.config``)."""

from __future__ import annotations

from typing import Any, TypeVar

T = TypeVar("T")


def as_subconfig(cls: type[T], value: Any) -> T:
    """Accept a dataclass instance or a mapping (e.g. an OmegaConf node) for a sub-config."""
    if isinstance(value, cls):
        return value
    if hasattr(value, "items"):
        return cls(**dict(value.items()))
    raise TypeError(f"robot config: expected {cls.__name__} or a mapping, got "
                    f"{type(value).__name__}")

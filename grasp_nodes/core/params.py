"""Tunables that a node offers as ROS parameters, declared once on the core's config
dataclasses (layer: core; no ROS).

A field made with :func:`param` carries its description, range and whether it may change
while the node runs; the nodes declare their parameters from these fields
(``nodes/common.py``) and ``config/nodes/*.yaml`` is checked against them by a test, so a
parameter's name, default, range and description live in one place.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


@dataclass(frozen=True)
class ParamSpec:
    """How a config field is offered as a parameter: ``description`` (with its unit), the
    closed range [``lo``, ``hi``] and ``read_only`` (read once at start or configure)."""

    description: str
    lo: float | None = None
    hi: float | None = None
    read_only: bool = False


def param(default, description: str, lo: float | None = None, hi: float | None = None, read_only: bool = False):
    """A dataclass field with ``default`` that a node offers as a parameter of the same name."""
    return field(default=default, metadata={"param": ParamSpec(description, lo, hi, read_only)})


@dataclass(frozen=True)
class Param:
    """One parameter of a config class: ``name``, ``default`` and its :class:`ParamSpec`."""

    name: str
    default: object
    spec: ParamSpec


def params_of(config_class) -> list[Param]:
    """The fields of ``config_class`` made with :func:`param`, in declaration order."""
    return [Param(f.name, f.default, f.metadata["param"]) for f in dataclasses.fields(config_class) if "param" in f.metadata]

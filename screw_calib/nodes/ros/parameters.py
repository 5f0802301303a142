"""ROS parameters declared from specs: descriptions, ranges checked, overrides in-process."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter

from screw_calib.core.errors import UsageError


@dataclass(frozen=True)
class ParameterSpec:
    """
    One ROS parameter: name, default, description and optional numeric range.

    Attributes
    ----------
    name : str
        Parameter name.
    default : Any
        Default value; its type fixes the parameter type (use a list of floats for arrays).
    description : str
        What the parameter means, with units.
    low, high : float or None
        Inclusive range for numbers (also checked element-wise for number lists).
    array_type : str
        For an empty-list default: ``'double'`` or ``'string'`` (the element type ROS cannot
        infer from ``[]``).
    choices : tuple of str
        For a string parameter: the values allowed (empty: any).

    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    array_type: str = 'double'
    choices: tuple[str, ...] = ()


def declare_parameters(node: Any, specs: Sequence[ParameterSpec]) -> dict[str, Any]:
    """
    Declare parameters with descriptors and return their values, checked against the specs.

    Raises
    ------
    UsageError
        If a value has the wrong type, is outside its range or is not one of its choices
        (message names the parameter, expected vs got).

    """
    values: dict[str, Any] = {}
    for spec in specs:
        descriptor = ParameterDescriptor(description=spec.description)
        scalar = isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool)
        if scalar and (spec.low is not None or spec.high is not None):
            low = -np.inf if spec.low is None else spec.low
            high = np.inf if spec.high is None else spec.high
            if isinstance(spec.default, int):
                descriptor.integer_range = [IntegerRange(
                    from_value=int(max(low, -2**62)), to_value=int(min(high, 2**62)), step=0)]
            else:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(low), to_value=float(high), step=0.0)]
        try:
            if isinstance(spec.default, list) and not spec.default:
                kind = (Parameter.Type.STRING_ARRAY if spec.array_type == 'string'
                        else Parameter.Type.DOUBLE_ARRAY)
                node.declare_parameter(spec.name, kind, descriptor)
            else:
                node.declare_parameter(spec.name, spec.default, descriptor)
        except ParameterException as err:  # wrong type, or outside the descriptor's range
            raise UsageError(f'parameter {spec.name}: {err}') from err
        value = node.get_parameter_or(spec.name, None).value
        if value is None:
            value = []
        elif isinstance(spec.default, list):
            value = list(value)
        values[spec.name] = value
        numbers = value if isinstance(value, (list, tuple)) else [value]
        for number in numbers:
            if isinstance(number, bool) or not isinstance(number, (int, float)):
                continue
            if (spec.low is not None and number < spec.low) or (
                    spec.high is not None and number > spec.high):
                raise UsageError(f'parameter {spec.name}: expected values in '
                                 f'[{spec.low}, {spec.high}], got {value!r}')
        if spec.choices and value not in spec.choices:
            raise UsageError(f'parameter {spec.name}: expected one of {spec.choices}, '
                             f'got {value!r}')
    return values


def overrides_list(overrides: dict[str, Any]) -> list[Any]:
    """``rclpy.parameter.Parameter`` overrides (they win over parameter files and defaults)."""
    return [Parameter(name, value=value) for name, value in overrides.items()]


def float_list(value: Any, name: str, size: int | None = None) -> list[float]:
    """
    Return a parameter holding a list of numbers as floats, optionally of a fixed length.

    Raises
    ------
    UsageError
        If ``value`` is not a list of numbers, or not of length ``size``.

    """
    try:
        items = [float(v) for v in value]
    except (TypeError, ValueError) as err:
        raise UsageError(f'parameter {name}: expected a list of numbers, got {value!r}') from err
    if size is not None and len(items) != size:
        raise UsageError(f'parameter {name}: expected {size} numbers, got {len(items)}')
    return items

"""Node parameters declared from one table per node: descriptors, checks and ``--help``.

Each node module lists its parameters as :class:`Param` rows in ``PARAMETERS``. The same
rows give the ``ParameterDescriptor`` (description, unit, range; ``ros2 param describe``
shows them), the check of the value a user passed (type, range, choices: a
:class:`ParameterError` that names the valid values, which ``run_node`` turns into one log
line and exit code 2 instead of a traceback), and the table ``--help`` prints. Parameters
are read once at start (read-only: restart the node to change one).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Iterable

ParameterValue = bool | int | float | str | list


class ParameterError(ValueError):
    """A parameter value the node cannot use (the message names the valid range)."""


@dataclasses.dataclass(frozen=True)
class Param:
    """One node parameter (``low``/``high`` inclusive, ``None`` for open ends)."""

    name: str
    default: ParameterValue
    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()

    @property
    def type_name(self) -> str:
        return {bool: 'bool', int: 'int', float: 'double', str: 'string',
                list: 'string[]'}[type(self.default)]

    def valid_values(self) -> str:
        """The valid values in words (``--help`` and error messages)."""
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        unit = f' {self.unit}' if self.unit else ''
        if self.low is not None and self.high is not None:
            return f'{self.low:g} to {self.high:g}{unit}'
        if self.low is not None:
            return f'at least {self.low:g}{unit}'
        if self.high is not None:
            return f'at most {self.high:g}{unit}'
        return f'any {self.type_name}'

    def check(self, value: Any) -> ParameterValue:
        """``value`` converted to this parameter's type (an int is a valid double).

        Raises:
            ParameterError: wrong type, NaN/inf, outside the range or not a choice.
        """
        kind = type(self.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if kind is list:
            ok = isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
        else:
            ok = isinstance(value, kind) and (kind is bool or not isinstance(value, bool))
        if not ok:
            raise ParameterError(f'parameter {self.name} = {value!r}: must be of type '
                                 f'{self.type_name} ({self.valid_values()})')
        if kind in (int, float):
            bad = (not math.isfinite(value) or (self.low is not None and value < self.low)
                   or (self.high is not None and value > self.high))
            if bad:
                raise ParameterError(f'parameter {self.name} = {value!r}: must be '
                                     f'{self.valid_values()}')
        if self.choices and value not in self.choices:
            raise ParameterError(f'parameter {self.name} = {value!r}: must be '
                                 f'{self.valid_values()}')
        return list(value) if kind is list else value

    def descriptor(self):
        """The ``rcl_interfaces`` descriptor (description with unit, range, read-only)."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
        text = self.description + (f' [{self.unit}]' if self.unit else '')
        d = ParameterDescriptor(description=text, read_only=True,
                                additional_constraints=self.valid_values())
        if isinstance(self.default, float) and (self.low is not None or self.high is not None):
            d.floating_point_range = [FloatingPointRange(
                from_value=float(self.low if self.low is not None else -math.inf),
                to_value=float(self.high if self.high is not None else math.inf))]
        elif isinstance(self.default, int) and not isinstance(self.default, bool) and (
                self.low is not None or self.high is not None):
            d.integer_range = [IntegerRange(
                from_value=int(self.low if self.low is not None else -2 ** 63),
                to_value=int(self.high if self.high is not None else 2 ** 63 - 1), step=1)]
        return d


def declare(node, params: Iterable[Param]) -> dict[str, ParameterValue]:
    """Declare every parameter on ``node`` with its descriptor; their checked values by name.

    Raises:
        ParameterError: the first value given on the command line or in a parameter file
            that the node cannot use.
    """
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.parameter import Parameter
    values = {}
    # rclpy keeps the command line's values here until a parameter is declared
    overrides = getattr(node, '_parameter_overrides', {})
    for p in params:
        override = overrides.get(p.name)
        if override is not None and override.type_ != Parameter.Type.NOT_SET:
            value = p.check(override.value)   # a clear message before rclpy's own checks
            if value is not override.value:   # `-p timeout:=1` for a double: take it as 1.0
                overrides[p.name] = Parameter(p.name, value=value)
        try:
            value = node.declare_parameter(p.name, p.default, p.descriptor()).value
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise ParameterError(f'parameter {p.name}: {exc} ({p.valid_values()})') from None
        values[p.name] = p.check(value)
    return values


def help_text(params: Iterable[Param]) -> str:
    """The parameter table of ``--help``."""
    rows = [(p.name, p.type_name, repr(p.default), p.valid_values(), p.description)
            for p in params]
    if not rows:
        return 'Parameters: none (ROS arguments go after --ros-args).'
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ['Parameters (--ros-args -p name:=value; read at start):']
    for r in rows:
        lines.append('  ' + '  '.join(r[i].ljust(widths[i]) for i in range(4)) + '  ' + r[4])
    return '\n'.join(lines)


def params_file_text(node_name: str, params: Iterable[Param]) -> str:
    """A ROS parameter file (``--ros-args --params-file``) with every default, each with its
    meaning and valid values as a comment."""
    import json
    lines = [f'# {node_name}: every parameter at its default (--ros-args --params-file FILE)',
             '/**:', '  ros__parameters:']
    for p in params:
        lines.append(f'    # {p.description}' + (f' [{p.unit}]' if p.unit else '')
                     + f'; {p.valid_values()}')
        lines.append(f'    {p.name}: {json.dumps(p.default)}')
    return '\n'.join(lines) + '\n'

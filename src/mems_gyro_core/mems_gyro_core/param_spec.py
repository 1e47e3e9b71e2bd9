# Copyright 2026 The mems_gyro Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
What one parameter is, and how a single value is checked against it.

The bottom of the parameter modules: :class:`ParamSpec` is the unit the
schema (:mod:`mems_gyro_core.param_schema`) is written in and the ROS nodes
build their ParameterDescriptors from, and :func:`check_value` is the one
type-and-range check every value passes, whether it comes from a params
file, a ``-p`` override or a node's declared parameter, so the message is
the same whichever way it enters.  :class:`ConfigError` lives here because
every layer above raises it.
"""

from dataclasses import dataclass
import math
from typing import Any, Optional, Tuple


class ConfigError(ValueError):
    """A parameter is missing, of the wrong type, out of range or inconsistent."""


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: its name, ROS type, default, meaning and allowed values."""

    name: str
    kind: str  # 'double' | 'integer' | 'bool' | 'string' | 'double_array' | 'string_array'
    default: Any
    description: str
    low: Optional[float] = None
    high: Optional[float] = None
    choices: Optional[Tuple[str, ...]] = None
    unit: str = ''

    def range_text(self) -> str:
        """Name the allowed values, as the error messages and the README table give them."""
        if self.choices:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        if self.low is not None or self.high is not None:
            return f'[{self.low}, {self.high}]'
        return 'any'


def check_value(spec: ParamSpec, value: Any) -> Any:
    """Return ``value`` checked against ``spec`` (arrays as tuples), or raise ConfigError."""
    name = spec.name
    k = spec.kind
    if k == 'double':
        if isinstance(value, bool) or not isinstance(value, float):
            if isinstance(value, int) and not isinstance(value, bool):
                raise ConfigError(f'{name}: expected a double, got the integer {value} '
                                  f'(write {value}.0: ROS 2 types YAML values by how they are '
                                  'written)')
            raise ConfigError(f'{name}: expected a double, got {type(value).__name__} {value!r}')
        if not math.isfinite(value):
            raise ConfigError(f'{name}: {value} is not finite; allowed range {spec.range_text()}')
    elif k == 'integer':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{name}: expected an integer, got {type(value).__name__} {value!r}')
    elif k == 'bool':
        if not isinstance(value, bool):
            raise ConfigError(f'{name}: expected true or false, got {value!r}')
    elif k == 'string':
        if not isinstance(value, str):
            raise ConfigError(f'{name}: expected a string, got {type(value).__name__} {value!r}')
        if spec.choices and value not in spec.choices:
            raise ConfigError(f'{name}: {value!r} is not allowed; {spec.range_text()}')
    elif k == 'double_array':
        if not isinstance(value, (list, tuple)) or not value:
            raise ConfigError(f'{name}: expected a non-empty list of doubles, got {value!r}')
        for v in value:
            if isinstance(v, bool) or not isinstance(v, float) or not math.isfinite(v):
                raise ConfigError(
                    f'{name}: every element must be a finite double (write 1.0, not 1), got {v!r}')
        value = tuple(float(v) for v in value)
    elif k == 'string_array':
        if not isinstance(value, (list, tuple)) or not value \
                or not all(isinstance(v, str) for v in value):
            raise ConfigError(f'{name}: expected a non-empty list of strings, got {value!r}')
        value = tuple(value)
    if k in ('double', 'integer'):
        if spec.low is not None and value < spec.low \
                or spec.high is not None and value > spec.high:
            raise ConfigError(f'{name} = {value} is out of range; allowed range '
                              f'{spec.range_text()}' + (f' {spec.unit}' if spec.unit else ''))
    return value

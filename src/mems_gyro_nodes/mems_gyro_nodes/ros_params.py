"""Declare the core's parameter schema on a node, and read it back validated.

Every node declares every parameter of :data:`mems_gyro_core.params.SCHEMA`
with a read-only descriptor (description, range), so `ros2 param describe`
documents them and one params file configures the whole graph.  Validation
is the core's, so a bad file gives the same message to a node and to the
reference engine; unknown keys in the file (typos) are refused too.
"""

from __future__ import annotations

from typing import Any, Dict

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.node import Node

from mems_gyro_core.params import SCHEMA, ConfigError, GyroConfig, ParamSpec, _check_value, config_from_flat

_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'integer': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'string': ParameterType.PARAMETER_STRING,
    'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'string_array': ParameterType.PARAMETER_STRING_ARRAY,
}

# parameters rclpy itself declares, or that belong to the ROS layer only
ROS_OWNED = frozenset({'use_sim_time', 'start_type_description_service'})


def descriptor_of(spec: ParamSpec) -> ParameterDescriptor:
    text = spec.description + (f' [{spec.unit}]' if spec.unit else '')
    d = ParameterDescriptor(name=spec.name, type=_TYPES[spec.kind], description=text, read_only=True)
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    if spec.kind == 'double' and (spec.low is not None or spec.high is not None):
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    elif spec.kind == 'integer' and (spec.low is not None or spec.high is not None):
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return d


def declare_gyro_parameters(node: Node) -> GyroConfig:
    """Declare the schema on ``node`` and return the validated configuration.

    Raises ConfigError (with the key and allowed range) on any bad value,
    including values rclpy itself refuses (wrong type, out of range).
    """
    overrides: Dict[str, Any] = {name: p.value for name, p in getattr(node, '_parameter_overrides', {}).items()}
    unknown = sorted(n for n in overrides if n not in {s.name for s in SCHEMA} and n not in ROS_OWNED
                     and not n.startswith('qos_overrides.'))
    if unknown:
        # the core builds the message (with suggestions)
        config_from_flat({n: overrides[n] for n in unknown})
    flat: Dict[str, Any] = {}
    for spec in SCHEMA:
        if spec.name in overrides:
            _check_value(spec, overrides[spec.name])  # the core's message, before rclpy's
        default = list(spec.default) if isinstance(spec.default, (list, tuple)) else spec.default
        try:
            p = node.declare_parameter(spec.name, default, descriptor_of(spec))
        except Exception as exc:  # rclpy's own type/range refusal
            raise ConfigError(f'{spec.name}: {exc}; allowed range {spec.range_text()}') from exc
        v = p.value
        flat[spec.name] = list(v) if isinstance(v, (list, tuple)) or hasattr(v, 'tolist') else v
    return config_from_flat(flat, source=_params_file_of(node))


def _params_file_of(node: Node) -> str:
    """The --params-file the node was started with, if any (relative CSV paths resolve against it)."""
    import sys
    args = sys.argv
    for i, a in enumerate(args[:-1]):
        if a == '--params-file':
            import os
            return os.path.abspath(args[i + 1])
    return ''

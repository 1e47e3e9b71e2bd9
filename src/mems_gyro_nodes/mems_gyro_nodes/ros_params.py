"""
Declare the core's parameter schema on a node, and read it back validated.

Every node declares every parameter of :data:`mems_gyro_core.params.SCHEMA`
with a read-only descriptor (description, range), so `ros2 param describe`
documents them and one params file configures the whole graph.  Validation
is the core's, so a bad file gives the same message to a node and to the
reference engine; unknown keys in the file (typos) are refused too.
"""

from __future__ import annotations

import os
import sys
from typing import Any, Dict, List, Optional, Sequence, Tuple

from mems_gyro_core.params import (check_value, config_from_flat, ConfigError, GyroConfig,
                                   ParamSpec, read_params_file, SCHEMA, SCHEMA_BY_NAME)
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.node import Node
import yaml

#: the command line the nodes of this process were started with (None: sys.argv); set by the runner
COMMAND_LINE: Optional[Sequence[str]] = None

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
    d = ParameterDescriptor(name=spec.name, type=_TYPES[spec.kind], description=text,
                            read_only=True)
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    if spec.kind == 'double' and (spec.low is not None or spec.high is not None):
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                     to_value=float(spec.high), step=0.0)]
    elif spec.kind == 'integer' and (spec.low is not None or spec.high is not None):
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return d


def declare_gyro_parameters(node: Node) -> GyroConfig:
    """
    Declare the schema on ``node`` and return the validated configuration.

    Raises ConfigError (with the key and allowed range) on any bad value,
    including values rclpy itself refuses (wrong type, out of range).
    """
    files, asked = command_line_parameters(_command_line(), node.get_name())
    for path in files:
        read_params_file(path, node.get_fully_qualified_name())   # refuses sections naming no node
    check_asked_types(asked)
    given = getattr(node, '_parameter_overrides', {})
    overrides: Dict[str, Any] = {name: p.value for name, p in given.items()}
    unknown = sorted(n for n in overrides if n not in SCHEMA_BY_NAME and n not in ROS_OWNED
                     and not n.startswith('qos_overrides.'))
    if unknown:
        # the core builds the message (with suggestions)
        config_from_flat({n: overrides[n] for n in unknown})
    flat: Dict[str, Any] = {}
    for spec in SCHEMA:
        if spec.name in overrides:
            check_value(spec, overrides[spec.name])  # the core's message, before rclpy's
        default = list(spec.default) if isinstance(spec.default, (list, tuple)) else spec.default
        try:
            p = node.declare_parameter(spec.name, default, descriptor_of(spec))
        except Exception as exc:  # rclpy's own type/range refusal
            raise ConfigError(f'{spec.name}: {exc}; allowed range {spec.range_text()}') from exc
        v = p.value
        flat[spec.name] = list(v) if isinstance(v, (list, tuple)) or hasattr(v, 'tolist') else v
    return config_from_flat(flat, source=_params_file_of(node))


def _params_file_of(node: Node) -> str:
    """Return the node's last --params-file, if any (relative CSV paths resolve against it)."""
    files, _ = command_line_parameters(_command_line(), node.get_name())
    return os.path.abspath(files[-1]) if files else ''


def _command_line() -> Sequence[str]:
    return COMMAND_LINE if COMMAND_LINE is not None else sys.argv


def command_line_parameters(argv: Sequence[str],
                            node_name: str) -> Tuple[List[str], List[Tuple[str, str]]]:
    """
    Return the ``--params-file`` paths and ``-p name:=value`` texts of the ROS arguments.

    Only what applies to ``node_name``: ``-p plant:noise.seed:=2`` is the
    plant's alone.  Arguments between ``--ros-args`` and ``--`` (or the end)
    are ROS arguments, as rcl reads them.
    """
    files: List[str] = []
    asked: List[Tuple[str, str]] = []
    in_ros = False
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == '--ros-args':
            in_ros = True
        elif a == '--':
            in_ros = False
        elif in_ros and a == '--params-file' and i + 1 < len(argv):
            files.append(argv[i + 1])
            i += 1
        elif in_ros and a in ('-p', '--param') and i + 1 < len(argv):
            rule = argv[i + 1]
            i += 1
            name, sep, text = rule.partition(':=')
            if not sep:
                continue          # rcl refuses it itself
            target, colon, param = name.rpartition(':')
            if colon and target.lstrip('/').rsplit('/', 1)[-1] != node_name:
                continue
            asked.append((param if colon else name, text))
        i += 1
    return files, asked


def check_asked_types(asked: Sequence[Tuple[str, str]]) -> None:
    """
    Refuse a ``-p`` value whose type the schema does not allow, naming the key.

    rcl parses ``-p`` values as YAML and, when a params file gives the same
    key a value of another type, silently keeps the file's value
    (``-p noise.seed:=1.5`` beside a file with ``seed: 1`` runs with seed
    1): so what was asked is compared with what is declared here, before rcl
    has a say.
    """
    for name, text in asked:
        spec = SCHEMA_BY_NAME.get(name)
        if spec is None:
            continue          # unknown keys are refused with suggestions below
        try:
            value = yaml.safe_load(text) if text.strip() else text
        except yaml.YAMLError:
            value = text      # rcl takes it as a string
        try:
            check_value(spec, list(value) if isinstance(value, tuple) else value)
        except ConfigError as exc:
            raise ConfigError(f'-p {name}:={text}: {exc}') from None

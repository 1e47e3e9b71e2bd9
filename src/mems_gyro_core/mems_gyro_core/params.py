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
Parameter schema, ROS 2 params-YAML loading and validation: the public entry point.

One schema serves every consumer: the reference engine reads a params file
through :func:`load_config`, and each ROS node declares exactly these
parameters (with descriptors built from :data:`SCHEMA`) and hands their values
to :func:`config_from_flat`.  So a value is validated by the same code,
with the same message, whichever way it enters.  Values are SI; the
nondimensionalisation happens later, in :mod:`mems_gyro_core.design`.

Users and the other packages import from here; the work is done in five
modules, each importing only those before it:

- :mod:`~mems_gyro_core.param_spec`: a parameter's declaration
  (:class:`ParamSpec`), the check of one value, :class:`ConfigError`;
- :mod:`~mems_gyro_core.param_schema`: the table of every parameter
  (:data:`SCHEMA`) and the README table drawn from it;
- :mod:`~mems_gyro_core.config_checks`: unknown keys and the cross-field checks;
- :mod:`~mems_gyro_core.gyro_config`: the typed configuration
  (:class:`GyroConfig` and its sections) and :func:`config_from_flat`;
- :mod:`~mems_gyro_core.params_file`: reading and writing ROS 2 params files
  (:func:`read_params_file`, :func:`load_config`, :func:`to_params_yaml`).

``python -m mems_gyro_core.params`` prints the README's parameter table.
"""

from .config_checks import check_config, checked_values, IGNORED_KEYS
from .gyro_config import (AddonParams, config_from_flat, ControllerParams, DemodulatorParams,
                          DeviceParams, DriveParams, ElectronicsParams, GyroConfig, GyroParams,
                          ImuParams, NoiseParams, PerturbationParams, ScenarioParams,
                          SensorParams, TempcoParams, TemperatureParams, TriadParams, TunerParams)
from .param_schema import (MOTION_SOURCES, SCENARIO_COMPONENTS, SCHEMA, SCHEMA_BY_NAME,
                           schema_markdown, SENSOR_SCHEMA)
from .param_spec import check_value, ConfigError, ParamSpec
from .params_file import (check_section_names, GRAPH_NODE_NAMES, load_config, read_params_file,
                          to_params_yaml)

__all__ = [
    'AddonParams', 'check_config', 'check_section_names', 'check_value', 'checked_values',
    'config_from_flat', 'ConfigError', 'ControllerParams', 'DemodulatorParams', 'DeviceParams',
    'DriveParams', 'ElectronicsParams', 'GRAPH_NODE_NAMES', 'GyroConfig', 'GyroParams',
    'IGNORED_KEYS', 'ImuParams', 'load_config', 'MOTION_SOURCES', 'NoiseParams', 'ParamSpec',
    'PerturbationParams', 'read_params_file', 'SCENARIO_COMPONENTS', 'ScenarioParams', 'SCHEMA',
    'SCHEMA_BY_NAME', 'schema_markdown', 'SENSOR_SCHEMA', 'SensorParams', 'TempcoParams',
    'TemperatureParams', 'to_params_yaml', 'TriadParams', 'TunerParams',
]


if __name__ == '__main__':
    print(schema_markdown())

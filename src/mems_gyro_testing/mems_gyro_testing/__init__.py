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
The one harness of mems_gyro's demo, bench and tests: domains, processes, /dev/shm, probes.

No launch files: a run leases its own ROS_DOMAIN_ID (:mod:`.domains`),
starts node executables as processes the way ``ros2 run`` would
(:mod:`.launcher`), talks to them from an in-process rclpy node
(:mod:`.probe`), and removes the Fast DDS files its dead processes left in
/dev/shm (:mod:`.shm`, and the ``clean_shm`` command). :class:`Sandbox`
ties a domain to its clean-up; :mod:`.fixtures` wraps all of it into pytest
fixtures. Importing this package does not import rclpy.
"""

from .domains import DomainLease, ENV_KEYS, lease_domain, ros_env, TEST_DOMAINS
from .launcher import (find_executable, GRAPH_NODES, NodeProcess, param_arg, params_file,
                       ProcessGroup, ProcessResult, python_command, ros_args)
from .probe import RclpyProbe
from .sandbox import Sandbox
from .shm import cleanup_shm, SHM_DIR, shm_files_of, shm_in_use, shm_owners, shm_snapshot

__all__ = [
    'DomainLease', 'ENV_KEYS', 'lease_domain', 'ros_env', 'TEST_DOMAINS',
    'find_executable', 'GRAPH_NODES', 'NodeProcess', 'param_arg', 'params_file', 'ProcessGroup',
    'ProcessResult', 'python_command', 'ros_args',
    'RclpyProbe', 'Sandbox',
    'cleanup_shm', 'SHM_DIR', 'shm_files_of', 'shm_in_use', 'shm_owners', 'shm_snapshot',
]

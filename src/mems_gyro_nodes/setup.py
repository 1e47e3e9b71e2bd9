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

import glob
import os

from setuptools import find_packages, setup

package_name = 'mems_gyro_nodes'

# The repository's parameter files (config/*.yaml, config/scenarios/*.yaml)
# are installed into share/mems_gyro_nodes/config/, so that an installed
# workspace finds them with
# ament_index_python.get_package_share_directory('mems_gyro_nodes').
# Paths are relative to this file's folder (colcon runs setup.py from here).
_HERE = os.path.dirname(os.path.abspath(__file__))


def _repo_files(pattern):
    found = glob.glob(os.path.join(_HERE, '..', '..', pattern))
    return sorted(os.path.relpath(p, _HERE) for p in found if os.path.isfile(p))


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # the Fast DDS profiles the nodes load (mems_gyro_nodes.dds_profile)
    package_data={package_name: ['fastdds_profile.xml', 'fastdds_localhost_profile.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages',
            ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', _repo_files('config/*.yaml')),
        ('share/' + package_name + '/config/scenarios',
            _repo_files('config/scenarios/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='mems_gyro maintainers',
    maintainer_email='mems-gyro@example.com',
    description='rclpy nodes of the mems_gyro graph.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'scenario = mems_gyro_nodes.scenario_node:main',
            'plant = mems_gyro_nodes.plant_node:main',
            'force_balance = mems_gyro_nodes.force_balance_node:main',
            'adaptive_addon = mems_gyro_nodes.adaptive_addon_node:main',
            'drive = mems_gyro_nodes.drive_node:main',
            'tuner = mems_gyro_nodes.tuner_node:main',
            'gyro_composed = mems_gyro_nodes.composed:main',
            'gyro_sensor = mems_gyro_nodes.gyro_sensor_node:main',
        ],
    },
)

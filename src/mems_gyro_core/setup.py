from setuptools import find_packages, setup

package_name = 'mems_gyro_core'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages',
            ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='mems_gyro maintainers',
    maintainer_email='mems-gyro@example.com',
    description='Pure numpy/scipy core of the mems_gyro MEMS gyroscope simulator (no rclpy).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'reproduce = mems_gyro_core.reproduce:main',
        ],
    },
)

"""ament_python package setup of ur10_bringup (scenario files and graph scripts)."""

from glob import glob

from setuptools import setup

package_name = 'ur10_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.xml')),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + package_name + '/config/programs', glob('config/programs/*.yaml')),
        ('share/' + package_name + '/config/timelines', glob('config/timelines/*.yaml')),
        ('lib/' + package_name, glob('scripts/*.sh')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='UR10 workspace maintainers',
    maintainer_email='maintainers@ur10-ws.dev',
    description='Scenarios, the loop composed with ROS (graph scripts) and without (offline).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'loop_container = ur10_bringup.loop_container:main',
            'offline_experiment = ur10_bringup.offline_cli:main',
            'run_graph = ur10_bringup.run_graph:main',
        ],
    },
)

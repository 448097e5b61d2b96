"""ament_python package setup of ur10_planner."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'ur10_planner'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='UR10 workspace maintainers',
    maintainer_email='maintainers@ur10-ws.dev',
    description='UR10 operational-space planner core (numpy) and the planner node.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'planner_node = ur10_planner.planner_node:main',
            'plan_report_test = ur10_planner.cli:report_test_main',
            'plan_program = ur10_planner.program_cli:main',
            'execute_motion = ur10_planner.execute_motion_client_node:main',
        ],
    },
)

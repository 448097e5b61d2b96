"""ament_python package setup of ur10_analysis."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'ur10_analysis'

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
    description='Bag recorder node, bag salvage tool and ROS-free replay analysis of the UR10.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'recorder_node = ur10_analysis.recorder_node:main',
            'salvage_bag = ur10_analysis.cli:salvage_main',
            'analyze_bag = ur10_analysis.cli:analyze_main',
        ],
    },
)

"""ament_python package setup of ur10_sim."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'ur10_sim'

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
    description='Kinematic UR10 simulator node: joint velocity commands in, joint states out.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'sim_node = ur10_sim.sim_node:main',
        ],
    },
)

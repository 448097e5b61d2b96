"""ament_python package setup of ur10_ros."""

from setuptools import find_packages, setup

package_name = 'ur10_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='UR10 workspace maintainers',
    maintainer_email='maintainers@ur10-ws.dev',
    description='ROS 2 plumbing shared by the UR10 nodes: topics, CDR wire codec, node helpers.',
    license='Apache-2.0',
    tests_require=['pytest'],
)

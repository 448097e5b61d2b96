"""ament_python package setup of ur10_kinematics."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'ur10_kinematics'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='UR10 workspace maintainers',
    maintainer_email='maintainers@ur10-ws.dev',
    description='UR10 kinematics core (numpy only): model, FK, IK, Jacobian, rotations, URDF.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'fk = ur10_kinematics.cli:fk_main',
            'ik = ur10_kinematics.cli:ik_main',
            'generate_urdf = ur10_kinematics.urdf:main',
        ],
    },
)

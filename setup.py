"""Build script of the robust_control_ros ament_python package."""
import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'robust_control_ros'


def config_files():
    """Every file under config/, installed under share/<package>/ with its folder structure."""
    entries = {}
    for root, _, files in os.walk('config'):
        for name in sorted(files):
            entries.setdefault(os.path.join('share', package_name, root), []).append(os.path.join(root, name))
    return sorted(entries.items())


# One executable per node; `ros2 run robust_control_ros <name>` finds them in
# lib/robust_control_ros (see setup.cfg).  `robust-control` is the user CLI.
NODE_EXECUTABLES = {
    'plant_simulator': 'robust_control_ros.nodes.plant_simulator:main',
    'barrier_controller': 'robust_control_ros.nodes.barrier_controller:main',
    'pmsm_hosm_controller': 'robust_control_ros.nodes.pmsm_hosm_controller:main',
    'ra_pkm_controller': 'robust_control_ros.nodes.ra_pkm_controller:main',
    'feature_tracker': 'robust_control_ros.nodes.feature_tracker:main',
    'visual_servo_controller': 'robust_control_ros.nodes.visual_servo_controller:main',
    'parameter_estimator': 'robust_control_ros.nodes.parameter_estimator:main',
    'bag_recorder': 'robust_control_ros.nodes.bag_recorder:main',
    'can_bridge': 'robust_control_ros.nodes.can_bridge:main',
    'sim_drives': 'robust_control_ros.nodes.sim_drives:main',
    'excitation_source': 'robust_control_ros.nodes.excitation_source:main',
    'control_loop': 'robust_control_ros.nodes.control_loop:main',
    'live_view': 'robust_control_ros.nodes.live_view:main',
}

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ] + config_files(),
    package_data={package_name: ['py.typed']},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='robust_control_ros maintainers',
    maintainer_email='maintainers@robust-control-ros.org',
    description='Robust controllers in closed loop over ROS 2 topics.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in NODE_EXECUTABLES.items()]
        + ['robust-control = robust_control_ros.cli:main'],
    },
)

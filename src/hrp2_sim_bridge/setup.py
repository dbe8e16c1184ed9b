from glob import glob

from setuptools import find_packages, setup

package_name = 'hrp2_sim_bridge'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
        ('share/' + package_name + '/urdf', glob('urdf/*')),
        ('share/' + package_name + '/data', glob('data/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='HRP-2 whole-body maintainers',
    maintainer_email='maintainers@hrp2-wholebody.org',
    description='MuJoCo simulation of the HRP-2-like robot as a ROS 2 node (lockstep, 1 kHz physics).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_bridge = hrp2_sim_bridge.sim_bridge_node:main',
        ],
    },
)

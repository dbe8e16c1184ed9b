from setuptools import find_packages, setup

package_name = 'hrp2_tasks'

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
    maintainer='HRP-2 whole-body maintainers',
    maintainer_email='maintainers@hrp2-wholebody.org',
    description='Shared ROS-free task pieces: WholeBodyPlan type, plan builders, task state, '
                'run statistics, time helpers.',
    license='Apache-2.0',
)

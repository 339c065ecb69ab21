from glob import glob

from setuptools import find_packages, setup

package_name = 'swarm_robot'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    package_data={'': ['*.yaml']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='swarm-inspect engineers',
    maintainer_email='swarm-inspect@example.org',
    description='Robot core (belief, decision, sharing, sensing, walk) and robot_node',
    license='MIT',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'robot_node = swarm_robot.robot_node:main',
            'opinion_talker = swarm_robot.opinion_talker:main',
            'opinion_listener = swarm_robot.opinion_listener:main',
        ],
    },
)

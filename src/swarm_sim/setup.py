from glob import glob

from setuptools import find_packages, setup

package_name = 'swarm_sim'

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
    description='Simulated arena, batch engine, sim_node and the nRF24 radio bridge',
    license='MIT',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'radio_bridge = swarm_sim.radio_bridge:main',
            'sim_node = swarm_sim.sim_node:main',
            'virtual_swarm = swarm_sim.virtual_swarm:main',
        ],
    },
)

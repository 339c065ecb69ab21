from glob import glob

from setuptools import find_packages, setup

package_name = 'swarm_analysis'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    package_data={'': ['*.yaml'],
                  package_name: ['web/*.html', 'web/*.js', 'web/*.css']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='swarm-inspect engineers',
    maintainer_email='swarm-inspect@example.org',
    description='Metrics, experiments, PSO, calibration, figures, recorder and monitor',
    license='MIT',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'dashboard = swarm_analysis.dashboard:main',
            'recorder = swarm_analysis.recorder:main',
            'swarm-analysis = swarm_analysis.cli:main',
            'trial_monitor = swarm_analysis.trial_monitor:main',
        ],
    },
)

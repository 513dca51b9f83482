from setuptools import find_packages, setup

package_name = 'swarmlift_bringup'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['campaigns/*.yaml']},  # the shipped campaign specs
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='swarmlift maintainers',
    maintainer_email='swarmlift@example.com',
    description='Bringup and tools of swarmlift',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'run_mission = swarmlift_bringup.launcher:main',
            'simulate = swarmlift_bringup.inprocess:main',
            'recorder = swarmlift_bringup.recorder:main',
            'replay = swarmlift_bringup.replay:main',
            'summary = swarmlift_bringup.bag_trajectory:main',
            'recover = swarmlift_bringup.bag:recover_main',
            'plot = swarmlift_bringup.plots:main',
            'agentctl = swarmlift_bringup.agentctl:main',
            'chaos = swarmlift_bringup.chaos:main',
            'campaign = swarmlift_bringup.campaign:main',
            'campaign-report = swarmlift_bringup.campaign_report:main',
        ],
    },
)

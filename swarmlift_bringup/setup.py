from setuptools import find_packages, setup

package_name = 'swarmlift_bringup'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='swarmlift maintainers',
    maintainer_email='swarmlift@example.com',
    description='The mission launcher of swarmlift',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'run_mission = swarmlift_bringup.launcher:main',
            'simulate = swarmlift_bringup.simulate:main',
            'agentctl = swarmlift_bringup.agentctl:main',
            'ground_station = swarmlift_bringup.ground_station:main',
            'goto = swarmlift_bringup.goto:main',
        ],
    },
)


from setuptools import find_packages, setup

package_name = 'swarmlift_bags'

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
    description='Bags of swarmlift: recorder, replay, recovery, summaries',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder = swarmlift_bags.recorder:main',
            'replay = swarmlift_bags.replay:main',
            'summary = swarmlift_bags.summary:main',
            'recover = swarmlift_bags.recovery:recover_main',
        ],
    },
)

from glob import glob

from setuptools import find_packages, setup

package_name = 'swarmlift_experiments'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/campaigns', sorted(glob('campaigns/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='swarmlift maintainers',
    maintainer_email='swarmlift@example.com',
    description='Campaigns and the chaos test of swarmlift',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'chaos = swarmlift_experiments.chaos.cli:main',
            'campaign = swarmlift_experiments.campaign.cli:main',
            'campaign-report = swarmlift_experiments.campaign.report:main',
        ],
    },
)

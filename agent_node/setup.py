from setuptools import find_packages, setup

package_name = 'agent_node'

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
    maintainer='swarmlift maintainers',
    maintainer_email='swarmlift@example.com',
    description='Decentralized controller of one swarmlift agent (Eq. 5, 40-45, 56, 64-66)',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'agent_node = agent_node.agent_ros:main',
        ],
    },
)

from setuptools import setup

package_name = 'graspbag_runtime_node'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    install_requires=['setuptools', 'graspbag-runtime'],
    zip_safe=True,
    maintainer='graspbag maintainers',
    maintainer_email='graspbag@example.com',
    description="graspbag's reference node: a learned grasp policy on a tactile hand",
    license='MIT OR Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': ['runtime_node = graspbag_runtime_node.node:main'],
    },
)

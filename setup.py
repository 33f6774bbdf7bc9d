"""Packaging for pedsem_ros (ament_python)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'pedsem_ros'

NODES = {
    'detector_node': 'pedsem_ros.nodes.detector:main',
    'tracker_node': 'pedsem_ros.nodes.tracker:main',
    'global_frame_node': 'pedsem_ros.nodes.global_frame:main',
    'aggregator_node': 'pedsem_ros.nodes.aggregator:main',
    'activity_learner_node': 'pedsem_ros.nodes.activity_learner:main',
    'semantic_mapper_node': 'pedsem_ros.nodes.semantic_mapper:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench', 'bench.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml') + glob('config/*.json')),
        ('share/' + PACKAGE + '/config/worlds', glob('config/worlds/*.yaml')),
        ('share/' + PACKAGE + '/config/examples', glob('config/examples/*.yaml')),
        ('share/' + PACKAGE + '/models', glob('models/*.json')),
    ],
    install_requires=[
        'setuptools',
        'numpy',
        'scipy',
        'scikit-learn',
        'opencv-python-headless<5',
        'rosbags',
        'PyYAML',
        'pyproj',
        'osmium',
    ],
    zip_safe=True,
    maintainer='pedsem_ros developers',
    maintainer_email='pedsem-dev@example.org',
    description='Semantic mapping of urban roads from pedestrian activity (ROS 2 Jazzy).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in NODES.items()]
        + ['pedsem = pedsem_ros.cli.main:main'],
    },
)

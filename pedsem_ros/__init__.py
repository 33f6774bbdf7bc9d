"""pedsem_ros: semantic mapping of the urban road environment from pedestrian activity."""

__version__ = '0.1.0'

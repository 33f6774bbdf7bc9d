"""Array type aliases for annotations: the dtype a function returns is part of its contract.

Inputs that are converted with ``np.asarray`` are annotated ``numpy.typing.ArrayLike``; structured
record arrays (:mod:`pedsem_ros.core.records`) are ``RecordArray``, since numpy's stubs cannot
name their fields.
"""
import numpy as np
import numpy.typing as npt

__all__ = ['FloatArray', 'Float32Array', 'IntArray', 'Int8Array', 'UInt8Array', 'BoolArray', 'RecordArray']

FloatArray = npt.NDArray[np.float64]
Float32Array = npt.NDArray[np.float32]
IntArray = npt.NDArray[np.int64]
Int8Array = npt.NDArray[np.int8]
UInt8Array = npt.NDArray[np.uint8]
BoolArray = npt.NDArray[np.bool_]
RecordArray = npt.NDArray[np.void]

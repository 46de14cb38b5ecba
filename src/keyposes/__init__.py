"""keyposes: key-frame extraction from human motion capture.

The public surface is small and imports no plotting, scikit-learn or Dask code::

    import keyposes
    from keyposes.pipeline import extract

    motion = keyposes.read("walk.bvh")          # BVH, ASF/AMC (.amc) or C3D
    ex = extract(motion)                         # the paper's method
    ex.record["keys"]
"""

from keyposes.errors import FormatError
from keyposes.io import read, write
from keyposes.motion import Motion, Skeleton

__version__ = "0.1.0"

__all__ = ["FormatError", "Motion", "Skeleton", "__version__", "read", "write"]

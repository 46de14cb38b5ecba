"""keyposes: key-frame extraction from human motion capture.

The public surface is small and imports no plotting or Dask code::

    import keyposes
    motion = keyposes.read("walk.bvh")
"""

from keyposes.errors import FormatError
from keyposes.motion import Motion, Skeleton

__version__ = "0.1.0"

__all__ = ["FormatError", "Motion", "Skeleton", "__version__"]

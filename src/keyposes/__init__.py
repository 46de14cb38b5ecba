"""keyposes: key-frame extraction from human motion capture.

The public surface, as the README uses it::

    import keyposes as kp

    motion = kp.read("walk.bvh")                 # BVH, ASF/AMC or C3D
    ex = kp.extract(motion)                      # the paper's method, its own count
    ex.result.keys                               # key frames, file numbering
    kp.extract(motion, kp.Settings(method="optimal", budget=kp.Budget(key_rate=0.04)))

Importing it pulls in no plotting, Dask or t-SNE code (matplotlib, openTSNE, scikit-learn
and ezc3d are imported when first used).
"""

from keyposes.clip import FEATURES, Clip
from keyposes.comparison import Comparison, compare
from keyposes.embedding import EMBEDDINGS, embed
from keyposes.errors import FormatError, OutputError, SettingsError
from keyposes.evaluation import evaluate
from keyposes.exporters import export
from keyposes.features import make_clip
from keyposes.io import read, write
from keyposes.metrics import MEASURES
from keyposes.motion import Motion, Skeleton
from keyposes.pipeline import extract
from keyposes.reconstruction import reconstruct
from keyposes.result import Errors, Extraction, Result
from keyposes.sample import sample_path
from keyposes.selection import SELECTORS, Budget, Inputs, Selector, inputs_for, select
from keyposes.settings import Settings
from keyposes.versions import version

__version__ = version()  # written once, in pyproject.toml

__all__ = [
    "EMBEDDINGS",
    "FEATURES",
    "MEASURES",
    "SELECTORS",
    "Budget",
    "Clip",
    "Comparison",
    "Errors",
    "Extraction",
    "FormatError",
    "Inputs",
    "Motion",
    "OutputError",
    "Result",
    "Selector",
    "Settings",
    "SettingsError",
    "Skeleton",
    "__version__",
    "compare",
    "embed",
    "evaluate",
    "export",
    "extract",
    "inputs_for",
    "make_clip",
    "read",
    "reconstruct",
    "sample_path",
    "select",
    "write",
]

"""MilliPCD: dense indoor point clouds from a handheld 60 GHz FMCW radar.

Library modules (numpy/h5py only unless noted): ``radar`` (RadarConfig), ``capture`` (the Capture file),
``imaging`` (backprojection, torch), ``metrics``. Command line: ``millipcd`` (``millipcd.cli``).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    # The one version number is pyproject.toml's; the installed metadata carries it (`pip install -e .`).
    __version__ = version("millipcd")
except PackageNotFoundError:   # a source tree on PYTHONPATH that was never installed
    __version__ = "0+unknown"

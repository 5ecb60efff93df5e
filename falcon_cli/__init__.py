"""The ``falcon`` command line: evaluation, data collection, training and benchmarks on our envs."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("falcon-visuomotor")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.1.0"

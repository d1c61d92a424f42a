"""RegenLab core: the ECT knee model, log analysis and simulation (numpy/scipy only, no web).

This module lists what other parts (backend, CLI) may import; everything else is private.
"""

from ._compiled_cache import configure_cache_dir as _configure_cache_dir

_configure_cache_dir()

from .errors import LogFormatError as LogFormatError
from .errors import LogTooLargeError as LogTooLargeError
from .errors import ParameterError as ParameterError
from .errors import RegenLabError as RegenLabError
from .samples import TrialSamples as TrialSamples

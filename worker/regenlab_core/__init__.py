"""RegenLab core: the ECT knee model, log analysis and simulation (numpy/scipy only, no web).

This module lists what other parts (backend, CLI) may import; everything else is private.
"""

from .errors import LogFormatError as LogFormatError
from .errors import ParameterError as ParameterError
from .errors import RegenLabError as RegenLabError
from .samples import TrialSamples as TrialSamples

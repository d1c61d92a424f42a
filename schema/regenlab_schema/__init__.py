"""RegenLab's shared contracts: the log channels, the device profile and result records."""

from .device import DEVICE_SCHEMA_VERSION as DEVICE_SCHEMA_VERSION
from .device import DeviceProfile as DeviceProfile
from .device import DriveParams as DriveParams
from .device import MotorParams as MotorParams
from .device import LegParams as LegParams
from .log_models import ProsthesisState as ProsthesisState
from .log_models import ProsthesisStateBlock as ProsthesisStateBlock
from .log_models import load_schema as load_schema
from .records import AnalysisSummary as AnalysisSummary
from .records import ControllerSummary as ControllerSummary
from .records import PhaseEnergyRecord as PhaseEnergyRecord
from .records import StridePhases as StridePhases
from .records import StrideRecord as StrideRecord
from .records import SummaryGroup as SummaryGroup
from .records import TrialAnalysisRecord as TrialAnalysisRecord
from .control import ControllerParams as ControllerParams
from .pwm_drive import PWM_DRIVE_PRESETS as PWM_DRIVE_PRESETS
from .pwm_drive import PwmDriveParams as PwmDriveParams

"""RegenLab's shared contracts: the log channels, the device profile and result records."""

from .device import DEVICE_SCHEMA_VERSION as DEVICE_SCHEMA_VERSION
from .device import DeviceProfile as DeviceProfile
from .device import DriveParams as DriveParams
from .device import LegParams as LegParams

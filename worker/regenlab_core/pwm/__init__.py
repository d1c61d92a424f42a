"""Passive PWM motor braking (dissertation chapters 3–4): a motor made to act as a strictly
passive, regenerating brake by PWM shorting of its leads into the supply.

One module per concern, in the order the chapters build them:

- `averaged`: the averaged switching model, z(u, ω), regimes, ω_MAX, supply power (3.7)–(3.16), (3.24)
- `switching`: the circuit integrated through individual PWM periods, validating `averaged`
- `metrics`: range, linearity and generation scores (3.22)–(3.25) and the Fig 3.5 sweeps
- `surfaces`: plot data for Figs 3.4 and 4.12 and the supply-power map
- `inversion`: Newton–Raphson feedforward (3.17)–(3.19), warm-started, as a numba kernel
- `lookup`: plane fit + lookup-table feedforward (4.15), exported as JSON or a C header
- `feedback`: PI current control with back-calculation anti-windup (3.20)–(3.21), combined controller
- `damping_emulation`, `emulation_linear`, `emulation_sim`, `emulation_summary`: conventional
  vs passive damping emulation (4.1)–(4.16): root locus, stability limit, time simulations
- `knee_drive`: the drive inside the knee swing simulator (commanded damping → duty → torque)
- `cli`: the `regenlab drive` commands

Only the most used names are re-exported here; import the rest from their modules.
"""

from .averaged import REGIME_NAMES as REGIME_NAMES
from .averaged import OperatingPoints as OperatingPoints
from .averaged import Regime as Regime
from .averaged import damping as damping
from .averaged import max_speed_rad_s as max_speed_rad_s
from .averaged import operating_points as operating_points
from .averaged import regime_boundary_duty as regime_boundary_duty
from .averaged import short_circuit_damping_nms_rad as short_circuit_damping_nms_rad
from .inversion import FeedforwardInverter as FeedforwardInverter
from .inversion import InversionResult as InversionResult
from .inversion import invert_damping as invert_damping

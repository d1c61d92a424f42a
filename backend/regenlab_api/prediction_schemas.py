"""Request model of `POST /api/trials/{trial_id}/predict`; the answer is the contract's
`regenlab_schema.prediction.PredictionRecord`, built by the core (`regenlab_core.predict`).

`parameters` is a `ControllerParams` object that may give only the fields it changes (the rest
take Table 5.3's values); an unknown name or a value outside its range is a 422 naming
`parameters.<name>`.  The drive names are the command line's (`KneeDriveName`).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from regenlab_core.control import CONFIGURATIONS
from regenlab_schema import ControllerParams
from regenlab_schema.prediction import PredictionLimits
from regenlab_schema.pwm_drive import IDEAL_DRIVE, KneeDriveName

#: A controller configuration the simulator knows (Fig 5.7(b)), as `regenlab predict --configuration` takes.
ConfigurationName = Literal[tuple(CONFIGURATIONS)]  # type: ignore[valid-type]


class PredictionIn(BaseModel):
    """Control-law parameters to predict the trial's recorded swings under, and how."""

    model_config = ConfigDict(extra="forbid", json_schema_serialization_defaults_required=True)

    parameters: ControllerParams = Field(
        default_factory=ControllerParams,
        description="Control-law parameters; fields left out keep Table 5.3's values")
    configuration: ConfigurationName | None = Field(  # type: ignore[valid-type]
        None, description="Simulate every stride under this configuration; null: each stride under the controller "
                          "it was recorded with")
    drive: KneeDriveName = Field(IDEAL_DRIVE, description="The knee's motor: the ideal damper, or braked by passive "
                                                          "PWM with the drive of Table 3.2 or Table 4.1")
    limits: PredictionLimits = Field(default_factory=PredictionLimits,
                                     description="Peak-flexion window and terminal-velocity limit of the warnings")

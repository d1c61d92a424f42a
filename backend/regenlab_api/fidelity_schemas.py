"""Response model of `GET /api/fidelity`: the core's `FidelityReport.to_dict()`, documented.

Every field is required and no other is allowed, so the document is exactly what the core sends
(`tests/service/test_fidelity_api.py` validates the core's report against it).
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class _Out(BaseModel):
    model_config = ConfigDict(extra="forbid")


class FidelityTargetOut(_Out):
    """The dissertation's figure: a printed value with its tolerance, or a band (null: unbounded)."""

    value: float | None = Field(description="The printed value, or null for a band (unit of the figure)")
    tolerance: float | None = Field(description="Accepted distance from the printed value (unit of the figure)")
    low: float | None = Field(description="Lowest accepted value, or null (unit of the figure)")
    high: float | None = Field(description="Highest accepted value, or null (unit of the figure)")


class FidelityFigureOut(_Out):
    """One figure of the dissertation with RegenLab's value for it."""

    id: str = Field(description="Stable figure id, e.g. ch5.swing.reverse_drive.baseline@1.0 (text, no unit)")
    source: str = Field(description="Whose figure it is: 'dissertation' or 'crank-slider paper' (text)")
    chapter: int | None = Field(description="Chapter of the dissertation; null for the crank-slider paper [1]")
    reference: str = Field(description="Where the dissertation gives it: section, figure, table (text, no unit)")
    description: str = Field(description="What the figure is and what it is computed from (text, no unit)")
    unit: str = Field(description="SI unit of the values, '1' for dimensionless (text)")
    dissertation: FidelityTargetOut = Field(description="The dissertation's value or band")
    tolerance_reason: str = Field(description="Why the tolerance or band is what it is (text, no unit)")
    regenlab: float | None = Field(description="RegenLab's value; null when not finite (unit of the figure)")
    residual: float | None = Field(
        description="Value − the printed value, or how far outside the band (negative below), 0 inside")
    ok: bool = Field(description="Within the tolerance or the band")
    inputs: dict[str, Any] = Field(description="The inputs used: source, speeds, seeds, digests (units in the names)")


class FidelityReportOut(_Out):
    """Every dissertation figure RegenLab recomputes, computed with the default device profile and
    controller parameters."""

    figures: list[FidelityFigureOut] = Field(description="The figures in report order")
    passed: bool = Field(description="Every figure within its tolerance")
    failed: list[str] = Field(description="Ids of the figures outside their tolerance (text, no unit)")
    profile: dict[str, Any] = Field(description="The device profile's digest and main fields (units in the names)")
    params: dict[str, Any] = Field(description="The controller parameters' digest and baseline extension ramp "
                                               "(units in the names)")

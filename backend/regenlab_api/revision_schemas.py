"""API schemas of parameter revisions, their diff, approval, the clinic policy and the audit trail."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from regenlab_schema import ControllerParams
from regenlab_schema.policy import ClinicPolicy

from .display_text import clean_display_text
from .schemas import UtcDateTime, _In, _Out


def _label(value: str) -> str:
    cleaned = clean_display_text(value)
    if not cleaned:
        raise ValueError("must contain visible characters")
    return cleaned


def _comment(value: str) -> str:
    # Line breaks are kept in a comment; every other invisible or direction-changing character goes.
    return "\n".join(clean_display_text(line) for line in value.replace("\r\n", "\n").split("\n")).strip()


RevisionLabel = Annotated[str, Field(min_length=1, max_length=200), AfterValidator(_label)]
RevisionComment = Annotated[str, Field(max_length=5000), AfterValidator(_comment)]


class ParameterSetIn(_In):
    label: RevisionLabel
    comment: RevisionComment = ""
    parameters: dict[str, Any] = Field(
        default_factory=dict, description="ControllerParams fields (GET /api/parameter-schema); those left out take "
                                          "their defaults, each value must be inside its x-clinical-range")
    device_id: str | None = Field(None, max_length=64, description="The device the revision is for (this clinic's)")
    parent_id: str | None = Field(None, max_length=64,
                                  description="The revision this one changes (the same patient's)")


class AuthorOut(BaseModel):
    id: str
    email: str


class ApprovalCheck(BaseModel):
    check: Literal["clinical_ranges", "passive_drive_limit", "peak_flexion", "terminal_velocity", "swing_duration",
                   "two_person_approval"]
    status: Literal["passed", "failed", "not_applicable"]
    detail: str
    strides: list[int] = Field(default_factory=list, description="Indices of the strides that failed it")


class ParameterSetOut(BaseModel):
    model_config = ConfigDict(json_schema_serialization_defaults_required=True)

    id: str
    patient_id: str
    revision: int = Field(description="1, 2, ... in the patient's history")
    label: str
    comment: str
    parameters: ControllerParams = Field(description="Complete: defaults filled in")
    device_id: str | None
    parent_id: str | None
    imported_from: str | None = Field(description="The revision id named by the export this was imported from")
    author: AuthorOut | None = Field(description="Who saved it (null once the account is gone)")
    created_at: UtcDateTime
    status: Literal["draft", "approved"]
    approved_by: AuthorOut | None
    approved_at: UtcDateTime | None
    approval_checks: list[ApprovalCheck] | None = Field(description="The checks that passed at approval")


class FieldChange(BaseModel):
    model_config = ConfigDict(populate_by_name=True, serialize_by_alias=True)

    from_: float = Field(alias="from")
    to: float


class DiffOut(BaseModel):
    id: str = Field(description="The revision diffed (the 'to' side)")
    against: str = Field(description="The revision it is compared with (the 'from' side)")
    changed: dict[str, FieldChange] = Field(description="Exactly the fields whose values differ")


class ClinicPolicyOut(BaseModel):
    model_config = ConfigDict(json_schema_serialization_defaults_required=True)

    policy: ClinicPolicy
    updated_by: AuthorOut | None
    updated_at: UtcDateTime | None


class AuditEventOut(_Out):
    id: int
    at: UtcDateTime
    actor_id: str
    actor_email: str
    action: str
    object_type: str
    object_id: str
    before: dict[str, Any] | None
    after: dict[str, Any] | None


class AuditPageOut(BaseModel):
    events: list[AuditEventOut] = Field(description="Newest first")
    total: int
    limit: int
    offset: int


"""Older stored layouts of the versioned contracts, and how a document in one is read.

A document written by an earlier RegenLab keeps its meaning: a device profile file, the
`regenlab.device` record of a log in the blob store (blobs are never rewritten), the profile of
a column-cache entry, an exported feedforward table.  Each versioned contract lists, for every
older layout version v, a `LayoutStep` to v + 1: the fields renamed, and the fields whose
default changed with the default layout v had.  A document in an older layout is brought to
the current one step by step before it is validated: its fields renamed, then each field whose
default changed filled in with the old default where the document omits it, so that an omitted
field keeps the value it stood for when the document was written.  Rows of the database are
rewritten once instead, by a migration.

Layout history:

* device profile 1 → 2 and feedforward table 1 → 2: N·m·s/rad is spelled `_nms_rad`, as in
  the log contract's `commanded_damping_nms_rad`, no longer with a `per` between N·m·s and
  rad (`OLD_NMS_RAD`).
* device profile 2 → 3: Table 5.2's friction is read on the lead screw by default
  (`drive.friction_frame` "lead_screw", was "knee"), and the leg's defaults are I = 0.30 kg·m²
  and l = 0.30 m (were 0.25 and 0.25).  A profile of layout 2 or older omitting them meant the
  old values, and is read with them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

#: The old spelling of N·m·s/rad in field names.  Written as two literals so that the text
#: substitution that made the rename, if run over this tree again, leaves the names of the old
#: layouts alone: outside the migrations already written, the tree spells it nowhere else.
OLD_NMS_RAD = "nms_" "per_rad"
NMS_RAD = "nms_rad"

FieldPath = tuple[str, ...]
#: Renames of one layout version to the next: path of the field in the old layout → its new name.
Renames = Mapping[FieldPath, str]


@dataclass(frozen=True)
class LayoutStep:
    """What changed from one layout version v to the next.

    `renames`: path of a field in layout v → its name in v + 1.  `old_defaults`: path (in layout
    v + 1) of each field whose default changed → the default of layout v, which a document of
    layout v omitting the field stood for."""

    renames: Renames = field(default_factory=dict)
    old_defaults: Mapping[FieldPath, Any] = field(default_factory=dict)

    def applied(self, document: dict[str, Any], what: str) -> dict[str, Any]:
        """`document` of layout v in layout v + 1 (its version key left as it is)."""
        return filled(renamed(document, self.renames, what), self.old_defaults)


def renamed(document: dict[str, Any], renames: Renames, what: str) -> dict[str, Any]:
    """`document` with each field at a path of `renames` renamed, in place in its object's key
    order; the caller's objects are not changed.  Paths through a missing field or a non-object
    are skipped.  An object holding both the old and the new name is a ValueError naming both."""
    out = dict(document)
    for path, new_name in renames.items():
        out = _renamed_at(out, path, new_name, what, ())
    return out


def _renamed_at(node: dict[str, Any], path: FieldPath, new_name: str, what: str, where: FieldPath) -> dict[str, Any]:
    head, rest = path[0], path[1:]
    if head not in node:
        return node
    if rest:
        child = node[head]
        if not isinstance(child, dict):
            return node
        return {**node, head: _renamed_at(child, rest, new_name, what, (*where, head))}
    if new_name in node:
        old, new = ".".join((*where, head)), ".".join((*where, new_name))
        raise ValueError(f"{what} has both {old} (the name of an older layout) and {new}; keep one")
    return {(new_name if key == head else key): value for key, value in node.items()}


def filled(document: dict[str, Any], defaults: Mapping[FieldPath, Any]) -> dict[str, Any]:
    """`document` with each field at a path of `defaults` that it omits set to its value there,
    objects on the way created where missing; the caller's objects are not changed.  Paths
    through a non-object are skipped, for the model's own validation to refuse."""
    out = dict(document)
    for path, value in defaults.items():
        out = _filled_at(out, path, value)
    return out


def _filled_at(node: dict[str, Any], path: FieldPath, value: Any) -> dict[str, Any]:
    head, rest = path[0], path[1:]
    if not rest:
        return node if head in node else {**node, head: value}
    child = node.get(head, {})
    if not isinstance(child, dict):
        return node
    return {**node, head: _filled_at(child, rest, value)}


def layout_version(value: Any) -> int | None:
    """A stored layout version as an integer (JSON may hold 1, 1.0 or "1"); None if it is none."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, str) and value.strip().isdigit():
        return int(value)
    return None


def upgraded(document: Any, *, what: str, current: int, steps: Mapping[int, LayoutStep],
             version_key: str = "schema_version") -> Any:
    """`document` in the current layout version `current`.

    `steps[v]` brings layout v to v + 1, for every older version v RegenLab reads.  A document
    without `version_key` is read as its field names say: the old names of every older layout
    are renamed (a name is never reused with another meaning, so this cannot change one written
    in the current layout) and no default is filled, an omitted field taking the current
    default; a contract whose stored documents may omit their version dates them before (see
    `DeviceProfile.read_stored`).  Any other version is a ValueError naming the versions read.
    Non-objects are returned as they are, for the model's own validation to refuse."""
    if not isinstance(document, dict):
        return document
    versions = sorted(steps)
    if version_key not in document:
        for version in versions:
            document = renamed(document, steps[version].renames, what)
        return document
    stored = document[version_key]
    version = layout_version(stored)
    if version == current:
        return document
    if version not in steps:
        oldest = versions[0] if versions else current
        readable = f"versions {oldest}–{current}" if oldest != current else f"version {current}"
        raise ValueError(f"unknown {what} {version_key} {stored!r}; this RegenLab reads {readable}")
    for step in range(version, current):
        document = steps[step].applied(document, what)
    return {**document, version_key: current}

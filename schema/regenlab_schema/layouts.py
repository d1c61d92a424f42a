"""Older stored layouts of the versioned contracts, and how a document in one is read.

A document written by an earlier RegenLab keeps its meaning: a device profile file, the
`regenlab.device` record of a log in the blob store (blobs are never rewritten), the profile of
a column-cache entry, an exported feedforward table.  Each versioned contract lists, for every
older layout version, the fields renamed since, and a document in an older layout is brought
to the current one by renaming them before it is validated.  Rows of the database are
rewritten once instead, by a migration.

Layout history:

* device profile 1 → 2 and feedforward table 1 → 2: N·m·s/rad is spelled `_nms_rad`, as in
  the log contract's `commanded_damping_nms_rad`, no longer with a `per` between N·m·s and
  rad (`OLD_NMS_RAD`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: The old spelling of N·m·s/rad in field names.  Written as two literals so that the text
#: substitution that made the rename, if run over this tree again, leaves the names of the old
#: layouts alone: outside the migrations already written, the tree spells it nowhere else.
OLD_NMS_RAD = "nms_" "per_rad"
NMS_RAD = "nms_rad"

FieldPath = tuple[str, ...]
#: Renames of one layout version to the next: path of the field in the old layout → its new name.
Renames = Mapping[FieldPath, str]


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


def upgraded(document: Any, *, what: str, current: int, renames_since: Mapping[int, Renames],
             version_key: str = "schema_version") -> Any:
    """`document` in the current layout version `current`.

    `renames_since[v]` renames layout v to v + 1, for every older version v RegenLab reads.  A
    document without `version_key` is read as its field names say: the old names of every older
    layout are renamed (a name is never reused with another meaning, so this cannot change one
    written in the current layout).  Any other version is a ValueError naming the versions read.
    Non-objects are returned as they are, for the model's own validation to refuse."""
    if not isinstance(document, dict):
        return document
    versions = sorted(renames_since)
    if version_key not in document:
        for version in versions:
            document = renamed(document, renames_since[version], what)
        return document
    stored = document[version_key]
    version = layout_version(stored)
    if version == current:
        return document
    if version not in renames_since:
        oldest = versions[0] if versions else current
        readable = f"versions {oldest}–{current}" if oldest != current else f"version {current}"
        raise ValueError(f"unknown {what} {version_key} {stored!r}; this RegenLab reads {readable}")
    for step in range(version, current):
        document = renamed(document, renames_since[step], what)
    return {**document, version_key: current}

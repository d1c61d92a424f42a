"""Display metadata of the contracts' numbers: label, symbol and SI unit in the JSON Schema.

Every number of a parameter set, an API request or a result record carries three extension
keywords in its JSON Schema, and so in the OpenAPI document and in the UI built from it:

* `x-label`: a short name for a form field or a table column, "torque constant";
* `x-symbol`: its symbol in the dissertation's notation, "k" ("" where it has none);
* `x-unit`: its SI unit, "N·m/A" ("1" when dimensionless).

A model declares labels and symbols once, beside its fields::

    model_config = ConfigDict(json_schema_extra=labelled(torque_constant_nm_per_a=("torque constant", "k"), ...))

The unit is the field's quantity type's (`quantities.Bounds` writes `x-unit` beside the range);
a plain `float` or `int` field takes the unit its name ends in.  Field names carry their unit
as a suffix (`_nm_per_a`, `_ohm`, `_rad_s`); `unit_of_name` reads it back, and a test holds
every `x-unit` to the unit of its field's name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

LABEL = "x-label"
SYMBOL = "x-symbol"
UNIT = "x-unit"
DIMENSIONLESS = "1"

Schema = dict[str, Any]

#: Unit of each name suffix (the last one or more `_`-separated words of a field name).
SUFFIX_UNITS: dict[str, str] = {
    "nms_rad_per_m_s": "(N·m·s/rad)/(m/s)",
    "rad_per_m_s": "rad/(m/s)",
    "nms_rad": "N·m·s/rad",
    "nm_rad": "N·m/rad",
    "j_s2_per_rad2": "J·s²/rad²",
    "j_per_rad2": "J/rad²",
    "a_s_per_rad": "A·s/rad",
    "nm_per_a": "N·m/A",
    "m_per_rad": "m/rad",
    "mm_per_rev": "mm/rev",
    "s_per_m": "s/m",
    "per_a_s": "1/(A·s)",
    "per_rad2": "1/rad²",
    "per_rad": "1/rad",
    "per_a": "1/A",
    "per_s": "1/s",
    "kg_m2": "kg·m²",
    "rad_s": "rad/s",
    "m_s2": "m/s²",
    "m_s": "m/s",
    "nm": "N·m",
    "ohm": "Ω",
    "rad": "rad",
    "kg": "kg",
    "hz": "Hz",
    "a": "A",
    "c": "C",
    "f": "F",
    "h": "H",
    "j": "J",
    "m": "m",
    "n": "N",
    "s": "s",
    "v": "V",
    "w": "W",
}
_LONGEST_SUFFIX = max(suffix.count("_") + 1 for suffix in SUFFIX_UNITS)
_NUMBERS = frozenset({"number", "integer"})


def unit_of_name(name: str) -> str:
    """The SI unit a field name ends in: "torque_constant_nm_per_a" → "N·m/A", "omega_rad_s" →
    "rad/s"; "1" when it ends in none ("gear_ratio", "duty", "n_current").  The longest known
    suffix wins, and a suffix is never the whole name ("n" is a count, not newtons)."""
    words = name.split("_")
    for length in range(min(_LONGEST_SUFFIX, len(words) - 1), 0, -1):
        unit = SUFFIX_UNITS.get("_".join(words[-length:]))
        if unit is not None:
            return unit
    return DIMENSIONLESS


def number_schemas(prop: Schema) -> list[Schema]:
    """The number schemas a property's values can take: itself, its array items, its `anyOf`
    branches (a nullable number); empty when it holds no numbers."""
    if prop.get("type") in _NUMBERS:
        return [prop]
    if prop.get("type") == "array":
        return number_schemas(prop.get("items", {}))
    return [found for option in prop.get("anyOf", []) for found in number_schemas(option)]


def labelled(**fields: tuple[str, str]) -> Callable[[Schema, type], None]:
    """A model's `json_schema_extra`: `x-label` and `x-symbol` of the named fields, given as
    (label, symbol); and on every numeric field `x-unit`, from its quantity type (found on the
    number itself, its array items or its non-null branch) or else from its name."""

    def extra(schema: Schema, model: type) -> None:
        properties: dict[str, Schema] = schema.get("properties", {})
        unknown = sorted(set(fields) - set(properties))
        if unknown:
            raise TypeError(f"{model.__name__} labels fields it does not have: {', '.join(unknown)}")
        for name, prop in properties.items():
            if name in fields:
                prop[LABEL], prop[SYMBOL] = fields[name]
            numbers = number_schemas(prop)
            if numbers and UNIT not in prop:
                prop[UNIT] = next((number[UNIT] for number in numbers if UNIT in number), unit_of_name(name))

    return extra

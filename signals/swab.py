"""The built-in UR5e swab schema: the paper's 24 inputs → the FSR inside the sponge, 300 Hz.

It is the default everywhere: a trial, dataset or model version that declares no schema
is a swab one, so every file written before schemas existed reads unchanged.
"""

from __future__ import annotations

from signals.schema import Channel, SignalSchema

SAMPLE_RATE_HZ = 300.0
ADC_PER_NEWTON = 120.0  # nominal, inside the calibrated 0-5 N range (paper)

JOINT_POSITIONS = tuple(f"q{i}" for i in range(1, 7))
JOINT_VELOCITIES = tuple(f"dq{i}" for i in range(1, 7))
JOINT_TORQUES = tuple(f"tau{i}" for i in range(1, 7))
WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")
#: The 24 model inputs, in order.
FEATURES: tuple[str, ...] = JOINT_POSITIONS + JOINT_VELOCITIES + JOINT_TORQUES + WRENCH
LABEL = "fsr"
#: The fixed leading columns of every swab trial file, in order.
COLUMNS: tuple[str, ...] = ("t", *FEATURES, LABEL)
#: Units of each fixed column, for metadata and docs.
UNITS: dict[str, str] = {
    "t": "s",
    **{c: "rad" for c in JOINT_POSITIONS},
    **{c: "rad/s" for c in JOINT_VELOCITIES},
    **{c: "N·m" for c in JOINT_TORQUES},
    **{c: "N" for c in WRENCH[:3]},
    **{c: "N·m" for c in WRENCH[3:]},
    LABEL: "ADC counts",
}
FEATURE_GROUPS: dict[str, tuple[str, ...]] = {
    "position": JOINT_POSITIONS,
    "velocity": JOINT_VELOCITIES,
    "torque": JOINT_TORQUES,
    "ft": WRENCH,
}
SURFACES = ("wood", "steel", "composite")
TOOLS = ("standard", "hard", "soft")
BASELINE = ("wood", "standard")
CONTEXT_LABELS = ("surface", "tool")

_GROUP_OF = {c: g for g, cols in FEATURE_GROUPS.items() for c in cols}

SWAB = SignalSchema(
    name="ur5e-swab",
    channels=tuple(Channel(c, UNITS[c], _GROUP_OF[c]) for c in FEATURES),
    label=Channel(LABEL, UNITS[LABEL], description="FSR inside the sponge"),
    sample_rate_hz=SAMPLE_RATE_HZ,
    context_labels=CONTEXT_LABELS,
    description="UR5e joint positions, velocities, commanded torques and wrist F/T → the "
                "FSR inside the swab's sponge (the paper's case)",
    extra={"label_per_newton": ADC_PER_NEWTON},
)


def label_unit(schema: SignalSchema) -> str:
    """Return the label's unit as messages and tables give it (``ADC`` for the swab)."""
    return "ADC" if schema == SWAB else schema.label.unit


def file_layout(schema: SignalSchema) -> SignalSchema:
    """Return the schema a version's trial files follow.

    A swab version trained on some of the swab's channels (an input ablation) still takes
    the swab's full trial files, as it did before schemas existed: the runtime picks its
    channels by name.
    """
    if (schema.name == SWAB.name and schema.label == SWAB.label
            and set(schema.feature_names) <= set(SWAB.feature_names)):
        return SWAB
    return schema

"""THE follower observation: one declaration of every entry (name, meaning, unit, which option
adds it), from which everything else follows — the compiled index constants of
:mod:`formation_env.measure`, the observation size and ``Box`` of every face, the tables in the
faces' docstrings (a test checks them against :func:`markdown_table`) and the field names a
trained model records.

Entries come in blocks, in this order: the always-present block, then one block per option
that is on (``slip_signals``, ``true_mu``, ``residual``, ``estimated_mu``), then the user's
extra entries (:class:`formation_env.hooks.ObservationTerm`). Adding a built-in entry is one
line here plus its computation in :func:`formation_env.measure._fill` (``o[NAME] = ...``).

Pure Python on purpose: the docs and tools read it without compiling anything.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

OPTIONS = ("slip_signals", "true_mu", "residual", "estimated_mu")
"""The EnvConfig flags that add a block of entries, in block order."""


@dataclass(frozen=True)
class ObservationField:
    """One entry of the follower observation."""

    name: str
    meaning: str
    unit: str = "—"
    option: str | None = None
    """The EnvConfig flag that adds it (one of OPTIONS); None: always present; "extra": a
    user's entry."""


_F = ObservationField
FIELDS: tuple[ObservationField, ...] = (
    _F("distance_error", "e_l = l − l_d", "m"),
    _F("bearing_error", "e_ψ = wrap(ψ − ψ_d)", "rad"),
    _F("distance_rate", "l̇", "m/s"),
    _F("bearing_rate", "ψ̇", "rad/s"),
    _F("sin_relative_heading", "sin γ (γ = θ_K + ψ − θ_j)"),
    _F("cos_relative_heading", "cos γ"),
    _F("forward_speed", "own forward speed v0", "m/s"),
    _F("turn_rate", "own turn rate φ̇", "rad/s"),
    _F("lateral_velocity", "own lateral velocity η̇ at P0 (0 without slip)", "m/s"),
    _F("wheel_speed_right", "right wheel speed ω1 (0 if kinematic)", "rad/s"),
    _F("wheel_speed_left", "left wheel speed ω2 (0 if kinematic)", "rad/s"),
    _F("leader_speed", "direct leader's v0 (broadcast)", "m/s"),
    _F("leader_turn_rate", "direct leader's φ̇ (broadcast)", "rad/s"),
    _F("leader_acceleration_x", "leader's look-ahead acceleration, own x", "m/s²"),
    _F("leader_acceleration_y", "leader's look-ahead acceleration, own y", "m/s²"),
    _F("leader_turn_acceleration", "direct leader's φ̈ (broadcast)", "rad/s²"),
    _F("distance", "l to the direct leader (with e_l: l_d)", "m"),
    _F("sin_bearing", "sin ψ (the l-ψ rates depend on ψ itself)"),
    _F("cos_bearing", "cos ψ"),
    _F(
        "slip_ratio_right", "slip ratio sr1, right (0 if no slip)", "—", "slip_signals"
    ),  # fmt: skip
    _F("slip_ratio_left", "slip ratio sr2, left", "—", "slip_signals"),  # fmt: skip
    _F("slip_angle", "slip angle sa", "rad", "slip_signals"),
    _F("true_mu", "μ under the robot (exact: privileged)", "—", "true_mu"),  # fmt: skip
    _F(
        "residual_action_0", "residual baseline: τ_R/τ_max or v/v_max", "—", "residual"
    ),  # fmt: skip
    _F(
        "residual_action_1", "residual baseline: τ_L/τ_max or ω/ω_max", "—", "residual"
    ),  # fmt: skip
    _F("estimated_mu", "μ̂, the robot's online estimate", "—", "estimated_mu"),  # fmt: skip
)


def block(option: str | None) -> tuple[ObservationField, ...]:
    """The entries one option adds (None: the always-present block), in order."""
    if option is not None and option not in OPTIONS:
        raise ValueError(f"observation option {option!r} is not one of {list(OPTIONS)}")
    return tuple(f for f in FIELDS if f.option == option)


def position(name: str) -> int:
    """Index of a built-in entry within its block (the compiled constants of measure.py)."""
    for option in (None, *OPTIONS):
        names = [f.name for f in block(option)]
        if name in names:
            return names.index(name)
    raise KeyError(f"no observation entry {name!r}; entries: {[f.name for f in FIELDS]}")


def fields(
    slip_signals: bool = False,
    true_mu: bool = False,
    residual: bool = False,
    extra: Sequence[ObservationField] = (),
    estimated_mu: bool = False,
) -> tuple[ObservationField, ...]:
    """Every entry of the observation with these options, in order."""
    on = {"slip_signals": slip_signals, "true_mu": true_mu, "residual": residual,
          "estimated_mu": estimated_mu}  # fmt: skip
    out = block(None)
    for option in OPTIONS:
        if on[option]:
            out += block(option)
    return out + tuple(extra)


def names(*args: bool, **kwargs: bool) -> tuple[str, ...]:
    """The entry names of :func:`fields` (same arguments)."""
    return tuple(f.name for f in fields(*args, **kwargs))


def markdown_table() -> str:
    """The observation table of the faces' docstrings. An option block's indices are those
    with every earlier option on; each block that is off shifts the later ones down."""
    rows = ["| index | name | meaning | unit |", "|---|---|---|---|"]
    for i, f in enumerate(FIELDS):
        meaning = f.meaning if f.option is None else f"[``{f.option}``] {f.meaning}"
        rows.append(f"| {i} | ``{f.name}`` | {meaning} | {f.unit} |")
    return "\n".join(rows)

"""The pneumatic snake robot's parameters (paper Sec. III-C), as plain data.

Torch-free on purpose: the run config (``ber_torchrl.config.RobotConfig``) mirrors
:class:`PneumaticParams` field for field and reads its defaults, its wiring tables and the
simulator names from here, before torch is loaded. The model that uses them is
``pneumatic`` (Eqs. 6, 9-11) on ``body``/``friction`` (Eqs. 3-7).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from ber_torchrl.envs.physics.checks import require_positive

if TYPE_CHECKING:
    from ber_torchrl.envs.physics.body import BodyParams
    from ber_torchrl.envs.physics.friction import FrictionParams

#: Six bending actuators of two sections each (four chambers: a left and a right per section).
ACTUATORS, SECTIONS = 6, 12
#: The simulators of one actuation period (``fused.PERIODS``): the numba kernel, and the
#: torch reference it is tested on (checked for stability at every step).
SIMULATORS = ("fused", "reference")
#: Largest RK4 step found stable for the default robot (docs/results/snake/convergence.md).
MAX_DT = 0.05
#: The default robot's top speed over the ground (m/s): 32.43 mm/s, the fastest constant-bias
#: gait of docs/results/snake/steering.md (``python -m ber_torchrl.validation.snake_steering``).
TOP_SPEED = 0.0325

Wiring = tuple[tuple[int, int], ...]


def per_actuator_wiring() -> Wiring:
    """One 90° phase step per actuator: actuator j (both its sections) has its left chambers on
    path (j mod 4) + 1 and its right chambers on ((j + 2) mod 4) + 1; 1.5 waves on the body."""
    per_section = SECTIONS // ACTUATORS
    actuators = [k // per_section for k in range(SECTIONS)]
    return tuple((j % 4 + 1, (j + 2) % 4 + 1) for j in actuators)


def per_section_wiring() -> Wiring:
    """One 90° phase step per section: section k's left chamber on path (k mod 4) + 1, its
    right chamber on ((k + 2) mod 4) + 1; three waves on the body (the first reading of Fig. 3B)."""
    return tuple((k % 4 + 1, (k + 2) % 4 + 1) for k in range(SECTIONS))


#: The named wiring tables: (left path, right path) per section from the tail, paths 1-4 of
#: Eq. 9. ``per_actuator`` is the default because its measured speeds and turning rates match
#: Table I (docs/results/snake/steering.md); ``per_section`` is the earlier reading.
WIRINGS: dict[str, Wiring] = {
    "per_actuator": per_actuator_wiring(),
    "per_section": per_section_wiring(),
}
DEFAULT_WIRING = "per_actuator"


def wiring_error(table: Sequence[Sequence[int]], sections: int | None = SECTIONS) -> str | None:
    """Why ``table`` is not a wiring (one pair of distinct paths in 1-4 per section, and
    ``sections`` rows unless None), or None."""
    if sections is not None and len(table) != sections:
        return f"must have {SECTIONS} sections (rows), got {len(table)}"
    for k, row in enumerate(table):
        if len(row) != 2:
            return f"section {k} must be [left, right], got {list(row)}"
        left, right = row
        if not {left, right} <= {1, 2, 3, 4} or left == right:
            return f"section {k} must be two distinct paths in 1-4, got {list(row)}"
    return None


@dataclass(frozen=True)
class PneumaticParams:
    """The robot of Sec. III-C (units kPa, m, s; ``../shared/paper/NOTES.md``).

    The paper gives only the friction ratios 1 : 1 : 1.5; μ_f = 0.2 is our choice (the small
    Froude number makes the gait depend on the ratios, not the level).
    """

    p_m: float = 276.0  # amplitude of the path pressures (kPa), Eq. 9
    b_m: float = 276.0  # largest bias (kPa), Eq. 10
    k_b: float = 0.058  # bending per pressure difference (1/(kPa·m)), Eq. 6
    period: float = 1.0  # actuation period T (s)
    segments_per_section: int = 4  # serpentine chain segments resolving each section
    wiring: Wiring = field(default_factory=lambda: WIRINGS[DEFAULT_WIRING])
    length: float = 0.5  # body length L (m)
    density: float = 1.08  # linear density ρ (kg/m)
    gravity: float = 9.81
    mu_f: float = 0.2  # forward Coulomb coefficient, Eq. 7
    mu_b: float = 0.2  # backward
    mu_t: float = 0.3  # transverse
    v_reg: float = 5e-3  # friction regularisation speed (m/s)

    def __post_init__(self) -> None:
        require_positive(
            p_m=self.p_m,
            b_m=self.b_m,
            k_b=self.k_b,
            period=self.period,
            segments_per_section=self.segments_per_section,
        )
        error = wiring_error(self.wiring, sections=None)
        if error:
            raise ValueError(f"wiring: {error}")
        _ = self.body, self.friction  # building them validates their parameters

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> PneumaticParams:
        """From plain values (a run config's), the wiring a table of [left, right] rows."""
        values = dict(values)
        if "wiring" in values:
            values["wiring"] = tuple(tuple(row) for row in values["wiring"])
        return cls(**values)

    # The body and friction models import torch, so they are imported where they are built.
    @property
    def body(self) -> BodyParams:
        from ber_torchrl.envs.physics.body import BodyParams

        return BodyParams(
            length=self.length,
            density=self.density,
            gravity=self.gravity,
            n_segments=len(self.wiring) * self.segments_per_section,
        )

    @property
    def friction(self) -> FrictionParams:
        from ber_torchrl.envs.physics.friction import FrictionParams

        return FrictionParams(mu_f=self.mu_f, mu_b=self.mu_b, mu_t=self.mu_t, v_reg=self.v_reg)

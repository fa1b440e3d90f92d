"""The isolator's actuator and the sensors of an active isolation loop.

An actuator is a force ``u`` in parallel with the isolator: between the unsprung body
and the platform, along the isolator (one per mount on a rocking platform). It follows
its command through a first-order lag of ``bandwidth`` [Hz], saturates at
``force_limit`` [N] and is commanded by a digital controller at ``sample_rate`` [Hz].
The sensors (platform accelerometer, isolator deflection, joint encoders, an optional tool
accelerometer) carry white noise of the given one-sided densities.

The model file's optional ``[isolator.actuator]`` table gives these fields (every key
optional, defaults below)::

    [isolator.actuator]
    force_limit = 1000.0          # N, saturation of each actuator
    stroke_limit = 0.02           # m, isolator deflection the actuator allows (reported)
    bandwidth = 50.0              # Hz, first-order lag of the force
    sample_rate = 1000.0          # Hz, controller rate
    accelerometer_noise = 2.5e-4  # m/s^2/sqrt(Hz), platform accelerometer
    deflection_noise = 1.0e-6     # m/sqrt(Hz), isolator deflection sensor
    encoder_noise = 1.0e-6        # rad/sqrt(Hz), joint encoders
    tool_accelerometer_noise = 2.5e-4   # m/s^2/sqrt(Hz); omit: no tool accelerometer
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from platvib.errors import SpecError

__all__ = ["ACTUATOR_KEYS", "Actuator", "read_actuator"]

#: Keys of the ``[isolator.actuator]`` table (the :class:`Actuator` fields, in file units).
ACTUATOR_KEYS = (
    "force_limit",
    "stroke_limit",
    "bandwidth",
    "sample_rate",
    "accelerometer_noise",
    "deflection_noise",
    "encoder_noise",
    "tool_accelerometer_noise",
)


@dataclass(frozen=True)
class Actuator:
    """Actuator and sensor figures of an active isolator (validated when built).

    Attributes:
        force_limit: Saturation of each actuator's force [N].
        stroke_limit: Isolator deflection the actuator allows [m] (checked and reported,
            not modelled as an end stop).
        bandwidth: Corner of the force's first-order lag [Hz]; ``math.inf``: ideal.
        sample_rate: Rate of the digital controller [Hz].
        accelerometer_noise: Platform accelerometer noise density [m/s^2/sqrt(Hz)].
        deflection_noise: Isolator deflection sensor noise density [m/sqrt(Hz)].
        encoder_noise: Joint encoder noise density [rad/sqrt(Hz)].
        tool_accelerometer_noise: Tool accelerometer noise density [m/s^2/sqrt(Hz)], or
            None: no tool accelerometer.
    """

    force_limit: float = 1000.0
    stroke_limit: float = 0.02
    bandwidth: float = 50.0
    sample_rate: float = 1000.0
    accelerometer_noise: float = 2.5e-4
    deflection_noise: float = 1.0e-6
    encoder_noise: float = 1.0e-6
    tool_accelerometer_noise: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.name == "tool_accelerometer_noise":
                continue
            if f.name == "bandwidth" and value == math.inf:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SpecError(f"must be a number, got {value!r}", field=f"actuator.{f.name}")
            if not (math.isfinite(value) and value > 0):
                raise SpecError(
                    f"must be a finite number > 0, got {value!r}", field=f"actuator.{f.name}"
                )
            object.__setattr__(self, f.name, float(value))
        if self.bandwidth != math.inf and self.bandwidth >= self.sample_rate / 2:
            raise SpecError(
                f"bandwidth {self.bandwidth:g} Hz must be below half the sample rate "
                f"({self.sample_rate / 2:g} Hz): the controller cannot command faster",
                field="actuator.bandwidth",
            )

    @property
    def ideal(self) -> bool:
        """True for an actuator without lag (the force follows its command at once)."""
        return self.bandwidth == math.inf


def read_actuator(table: Any, *, file: str | None = None) -> Actuator:
    """The :class:`Actuator` of an ``[isolator.actuator]`` table.

    Args:
        table: The parsed TOML table.
        file: The model file, for messages.

    Raises:
        SpecError: not a table, an unknown key, or a value out of range (names the field).
    """
    if not isinstance(table, Mapping):
        raise SpecError("must be a table", file=file, field="isolator.actuator")
    for key in table:
        if key not in ACTUATOR_KEYS:
            raise SpecError(
                f"unknown key (valid keys: {', '.join(sorted(ACTUATOR_KEYS))})",
                file=file,
                field=f"isolator.actuator.{key}",
            )
    try:
        return Actuator(**dict(table))
    except SpecError as exc:
        raise SpecError(exc.message, file=file, field=f"isolator.{exc.field}") from None

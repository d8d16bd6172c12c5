"""The gains and limits of a tile's leg controllers: the motor model's configuration
(:mod:`tilenode.hardware.motor`), also what the firmware emulator runs."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MotorConfig:
    """Gains and limits of the leg controllers (rad, s).

    Defaults: position loop kp 30 1/s, ki 0; velocity loop kp 80 1/s, ki 0 (the model has
    no load torque to reject, and an I term only adds overshoot and a slow tail);
    max_speed 3 rad/s, max_accel 60 rad/s², inner rate 1 kHz, watchdog 0.1 s.
    """

    pos_kp: float = 30.0
    pos_ki: float = 0.0
    vel_kp: float = 80.0
    vel_ki: float = 0.0
    max_speed: float = 3.0
    max_accel: float = 60.0
    substep: float = 0.001
    watchdog: float = 0.1

"""Open-loop oscillator expert for MuJoCo locomotion (Raffin et al., 2023, "An open-loop baseline").

Every actuated joint tracks a sine wave with a shared phase ``theta``::

    q_des_i = a_i * sin(theta + phi_i) + b_i,    theta += omega * dt every env step
    u_i     = clip(kp * (q_des_i - q_i) - kd * qdot_i, action_low_i, action_high_i)

The desired angles ignore the observation (open loop); only the PD tracking reads the
joint angles and velocities, taken from the simulator. With the paper's Swimmer settings
(a = 1, b = 0, omega = 2 pi 0.62 rad/s, phases 2 pi [0, 0.95]) it reaches a return of
about 351 in 1000 steps, close to the paper's Swimmer expert (359.5).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["OpenLoopOscillator", "SWIMMER_OSCILLATOR"]


@dataclass
class OpenLoopOscillator:
    """Sine-wave joint targets tracked by a PD controller.

    Args:
        amplitude: ``a``, one per actuated joint or one for all (radians).
        phase: ``phi``, one per actuated joint (radians).
        frequency: Oscillation frequency in Hz (``omega = 2 pi frequency``).
        offset: ``b``, one per joint or one for all (radians).
        kp: Proportional gain of the PD controller.
        kd: Derivative gain of the PD controller.
    """

    amplitude: Sequence[float] | float
    phase: Sequence[float]
    frequency: float
    offset: Sequence[float] | float = 0.0
    kp: float = 10.0
    kd: float = 0.5
    theta: float = field(default=0.0, init=False)

    def reset(self, env) -> None:
        """Bind to ``env`` (a Gymnasium MuJoCo env, possibly wrapped) and restart the phase."""
        sim = env.unwrapped
        model = sim.model
        joints = model.actuator_trnid[:, 0]
        self._data = sim.data
        self._qpos = model.jnt_qposadr[joints]
        self._qvel = model.jnt_dofadr[joints]
        self._dt = float(sim.dt)
        self._low = env.action_space.low.astype(np.float64)
        self._high = env.action_space.high.astype(np.float64)
        n = len(joints)
        self._a = np.broadcast_to(np.asarray(self.amplitude, dtype=np.float64), (n,))
        self._b = np.broadcast_to(np.asarray(self.offset, dtype=np.float64), (n,))
        self._phi = np.asarray(self.phase, dtype=np.float64)
        if self._phi.shape != (n,):
            raise ValueError(f"phase has {self._phi.size} value(s); the env has {n} actuated joints")
        self.theta = 0.0

    def act(self, obs: np.ndarray | None = None) -> np.ndarray:
        """The action for the current simulator state (``obs`` is ignored: open loop); advances the phase."""
        q = self._data.qpos[self._qpos]
        qdot = self._data.qvel[self._qvel]
        q_des = self._a * np.sin(self.theta + self._phi) + self._b
        self.theta += 2.0 * math.pi * self.frequency * self._dt
        u = self.kp * (q_des - q) - self.kd * qdot
        return np.clip(u, self._low, self._high).astype(np.float32)


#: The paper's Swimmer expert ("standard settings Open-Loop Baseline").
SWIMMER_OSCILLATOR = dict(amplitude=1.0, offset=0.0, frequency=0.62, phase=(0.0, 2.0 * math.pi * 0.95), kp=10.0, kd=0.5)

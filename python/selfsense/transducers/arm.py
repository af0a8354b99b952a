"""Robotic arm driven by two Peano-HASEL actuators lifting a load (seed Fig. 1c / Fig. 7).

The closed-loop harness closes a PID loop around this plant (Trek 50/12 amplifier, self-sensing
feedback). Model:

* a rigid arm pivoting at one end, horizontal (angle 0) when the actuators are unzipped;
  the load hangs at ``load_arm`` from the pivot, the arm's own mass acts at half that;
* ``n_actuators`` identical Peano-HASELs (electrically in parallel, mechanically side by
  side) pull on the arm at a moment arm ``actuator_arm``; a contraction ``d`` turns the arm
  by ``theta = d / actuator_arm`` and lifts the load by ``y = load_arm * sin(theta)``;
* the gravity torque ``(W_load + m_arm g / 2) * load_arm * cos(theta)`` is shared by the
  actuators: each carries ``F = torque / (n_actuators * actuator_arm)``;
* each actuator follows :class:`~selfsense.transducers.hasel.PeanoHasel` (quasi-static
  zipping model, overdamped dynamics with asymmetric activation/relaxation damping and a
  hydraulic lag); inertia of arm and load is neglected (the damping dominates: see
  ``docs/transducers.md``).

``load`` is the weight of the payload in newtons (seed: 20 g, ``weight(0.02)``);
``displacement`` is the rise of the load ``y`` (m); ``capacitance`` is that of the
actuators in parallel (F). With the defaults the seed's operating range of Fig. 7
(3.25 kV ± 2.25 kV) maps to about 3-28 mm, covering the 4-24 mm span of its closed-loop
references (4, 16 and 24 mm need 1.10, 2.39 and 3.95 kV). Open-loop voltage steps between
those references rise (10-90 %) in 85-95 ms and fall in 300-340 ms; dropping to 0 V, the
passive falls take 100-140 ms. A PID loop around it can therefore reach the seed's
closed-loop rise of 100-267 ms and fall of 120-340 ms, and cannot fall faster than the
passive plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from selfsense.errors import ParameterError
from selfsense.transducers.base import (
    STANDARD_GRAVITY,
    QuasiStatic,
    Transducer,
    _as_float_array,
    validate_params,
)
from selfsense.transducers.hasel import HaselState, PeanoHasel, PeanoHaselParams

__all__ = ["HaselArm", "HaselArmParams"]


def _arm_actuator_default() -> PeanoHaselParams:
    return PeanoHaselParams(damping_activation=1.0, damping_relaxation=2.5, hydraulic_lag=0.01)


@dataclass(frozen=True)
class HaselArmParams:
    """Parameters of the two-Peano-HASEL arm (SI units).

    Parameters
    ----------
    actuator : PeanoHaselParams
        Each actuator; default the seed's 8-pouch Peano-HASEL with damping chosen for the
        arm's light load (1.0 / 2.5 N·s/m activation / relaxation, 10 ms hydraulic lag).
    n_actuators : int
        Actuators pulling together (seed: 2).
    load_arm : float
        Pivot to load distance (m).
    actuator_arm : float
        Moment arm of the actuators about the pivot (m).
    arm_mass : float
        Mass of the arm (kg), acting at half ``load_arm``; 0 allowed.
    max_step : float
        Longest internal mechanical step (s).
    """

    actuator: PeanoHaselParams = field(default_factory=_arm_actuator_default)
    n_actuators: int = 2
    load_arm: float = 0.10
    actuator_arm: float = 0.08
    arm_mass: float = 0.005
    max_step: float = 2e-4

    def __post_init__(self) -> None:
        if not isinstance(self.actuator, PeanoHaselParams):
            raise ParameterError(
                "HaselArmParams.actuator must be a PeanoHaselParams",
                parameter="actuator",
                value=self.actuator,
            )
        validate_params(self, allow_zero=("arm_mass",))


class _ArmActuator(PeanoHasel):
    """A Peano-HASEL whose load is the arm's gravity torque (depends on its contraction)."""

    def __init__(self, arm: HaselArmParams) -> None:
        super().__init__(arm.actuator)
        self.max_step = float(arm.max_step)
        self._arm = arm
        self._share = arm.load_arm / (arm.n_actuators * arm.actuator_arm)
        self._arm_w = 0.5 * arm.arm_mass * STANDARD_GRAVITY

    def _load_at(self, load: float, out: float) -> tuple[float, float]:
        k = (load + self._arm_w) * self._share
        th = out / self._arm.actuator_arm
        return k * math.cos(th), -k * math.sin(th) / self._arm.actuator_arm

    def tension(self, load: Any, out: Any) -> np.ndarray:
        """Tension (N) in each actuator for tip ``load`` (N) at contraction ``out`` (m)."""
        return (
            (np.asarray(load) + self._arm_w)
            * self._share
            * np.cos(np.asarray(out) / self._arm.actuator_arm)
        )


class HaselArm(Transducer):
    """Two Peano-HASELs lifting a load on a lever (seed Fig. 1c / 7).

    Parameters
    ----------
    params : HaselArmParams, optional
        Defaults reproduce the seed's 4-24 mm working range with 20 g.

    Examples
    --------
    >>> from selfsense.transducers import HaselArm, weight
    >>> arm = HaselArm()
    >>> v = arm.voltage_for_displacement(16e-3, weight(0.02))
    >>> abs(float(arm.displacement(v, weight(0.02))) - 16e-3) < 1e-6
    True
    """

    load_kind = "force"

    def __init__(self, params: HaselArmParams | None = None) -> None:
        self.p = params if params is not None else HaselArmParams()
        self.actuator = _ArmActuator(self.p)
        self.max_step = float(self.p.max_step)

    # kinematics ---------------------------------------------------------------------
    def lift(self, contraction: Any) -> np.ndarray:
        """Rise of the load (m) for an actuator contraction (m)."""
        return self.p.load_arm * np.sin(np.asarray(contraction, dtype=float) / self.p.actuator_arm)

    def contraction(self, lift: Any) -> np.ndarray:
        """Actuator contraction (m) for a rise of the load (m); inverse of :meth:`lift`."""
        y = _as_float_array("displacement", lift)
        if np.any(np.abs(y) >= self.p.load_arm):
            raise ParameterError(
                "displacement must be smaller than load_arm",
                parameter="displacement",
                index=int(np.flatnonzero(np.abs(y) >= self.p.load_arm)[0]),
            )
        return self.p.actuator_arm * np.arcsin(y / self.p.load_arm)

    @property
    def stroke(self) -> float:
        """Largest rise of the load (m), at full zipping."""
        return float(self.lift(min(self.actuator.stroke, 0.5 * math.pi * self.p.actuator_arm)))

    # quasi-static --------------------------------------------------------------------
    def _alpha_eq(self, v2: np.ndarray, load: np.ndarray) -> np.ndarray:
        act = self.actuator
        lo = np.full(v2.shape, act.alpha0)
        hi = np.full(v2.shape, act.alpha_max)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            _, _, out, _, phi = act._geometry(mid)
            strong = phi * v2 > act.tension(load, out)
            lo = np.where(strong, mid, lo)
            hi = np.where(strong, hi, mid)
        a = 0.5 * (lo + hi)
        blocked = float(act._geometry(act.alpha0)[4]) * v2 <= act.tension(load, 0.0)
        return np.where(blocked, act.alpha0, a)

    def quasi_static(self, v: Any, load: Any = 0.0, v_retained: Any = 0.0) -> QuasiStatic:
        """Quasi-static state of the arm at voltage ``v`` (V) with payload weight ``load`` (N).

        Returns
        -------
        QuasiStatic
            ``capacitance`` of the actuators in parallel (F); ``displacement``: rise of the
            load (m); ``force``: total actuator tension (N, all actuators together).
        """
        act = self.actuator
        v2, la = act._inputs(v, load, v_retained)
        a = self._alpha_eq(v2, la)
        _, _, out, _, phi = act._geometry(a)
        out = np.maximum(out, 0.0)
        f = self.p.n_actuators * np.minimum(act.tension(la, out), np.nan_to_num(phi) * v2)
        return QuasiStatic(self.p.n_actuators * act._sensed(a), self.lift(out), f)

    def voltage_for_displacement(self, displacement: Any, load: Any = 0.0) -> np.ndarray:
        """Voltage (V, ≥ 0) that holds the load at ``displacement`` (m) quasi-statically.

        Inverse of :meth:`displacement` on ``[0, stroke)``; at 0 it returns the activation
        voltage (the largest voltage that leaves the arm down). Useful for feed-forward.
        """
        la = _as_float_array("load", load)
        d = self.contraction(displacement)
        act = self.actuator
        a = act.alpha_for_displacement(np.clip(d, 0.0, None))
        phi = act._geometry(a)[4]
        return np.sqrt(act.tension(la, d) / phi)

    def displacement_range(
        self, v_min: float, v_max: float, load: float = 0.0
    ) -> tuple[float, float]:
        """Rise of the load (m) at ``v_min`` and ``v_max`` (V)."""
        y = self.displacement(np.array([v_min, v_max]), load)
        return float(y[0]), float(y[1])

    # dynamics --------------------------------------------------------------------------
    def initial_state(
        self, v: float = 0.0, load: float = 0.0, v_retained: float | None = None
    ) -> HaselState:
        """Rest state at a held ``v`` (V) with payload ``load`` (N)."""
        act = self.actuator
        vr = act.p.retention_gain * float(v) if v_retained is None else float(v_retained)
        v2, la = act._inputs(v, load, vr)
        a = float(self._alpha_eq(v2, la))
        return HaselState(a, max(float(act._geometry(a)[2]), 0.0), vr)

    def _advance(
        self, state: HaselState, v_mean: float, v2_mean: float, load: float, h: float
    ) -> HaselState:
        return self.actuator._advance(state, v_mean, v2_mean, load, h)

    def state_force(self, state: HaselState, v: float) -> float:
        """Total electrostatic tension (N) of the actuators in ``state`` at voltage ``v`` (V)."""
        return self.p.n_actuators * self.actuator.state_force(state, v)

    def _observe(self, state: HaselState) -> tuple[float, float]:
        c = self.actuator._c_lookup(state.alpha)
        return self.p.n_actuators * c, self.p.load_arm * math.sin(
            state.displacement / self.p.actuator_arm
        )

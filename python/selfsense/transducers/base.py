"""Common interface of the transducer models: quasi-static maps and block stepping.

Every model answers the same questions for an applied voltage ``v`` (V) and an external
mechanical input ``load``:

* quasi-statically, :meth:`Transducer.quasi_static` (and the shortcuts
  :meth:`~Transducer.capacitance`, :meth:`~Transducer.displacement`,
  :meth:`~Transducer.force`), vectorised over numpy arrays;
* dynamically, :meth:`Transducer.step` advances a state over a *block* of samples and
  :meth:`Transducer.simulate` runs a whole record.

Units and sign conventions
--------------------------
``load`` is a **force in newtons** for the actuators (``load_kind == "force"``): the weight
hanging on a Peano-HASEL or the arm (use :func:`weight` to convert kilograms), the
compressive weight on a folded-HASEL stack, an extra radial pull on a DEA. For the stretch
sensor (``load_kind == "displacement"``) it is the imposed extension in metres. Voltage
enters the electrostatics as V² (polarity does not matter except through charge
retention). Capacitance is in farads, displacement in metres, force in newtons.

Block stepping
--------------
A circuit simulator runs at 40 kHz-1 MHz, while the mechanics of these transducers have a
bandwidth below ~1 kHz. :meth:`Transducer.step` therefore takes a whole block of voltage
samples ``v[k]`` (each held for one sample period ``dt``) and advances the mechanics on a
coarse internal step of at most ``max_step`` seconds (the model's parameter, 0.2 ms for
the HASELs): samples are grouped into chunks of ``m = floor(max_step / dt)`` samples, the
chunk's mean of v and of v² drive one mechanical sub-step (the electrostatic force depends
on the mean of V², so ripple and the sensing sine are averaged correctly), and the
capacitance and displacement at every sample are linearly interpolated between the chunk
boundaries. When ``dt`` is longer than ``max_step`` (a 90 Hz control loop, say) each sample
is subdivided instead. The cost is one pure-Python sub-step (a few µs) per chunk, whatever
the block length: at 1 MHz and ``max_step = 1e-4`` s that is 10 000 sub-steps per simulated
second (measured on the 2-core development machine under load, Peano-HASEL: 0.05-0.09 s
of CPU per simulated second at 1 MHz in 1000-sample blocks, ≈ 0.026 s in blocks of
10 000 samples or more, of which ≈ 0.015 s is the mechanics itself). The state returned by
:meth:`step` is at the end of the block, so blocks of any length can be chained; results
do not depend on the block length beyond the chunk-boundary effect (< 0.5 % of the range,
tested).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import fields
from typing import Any, ClassVar, NamedTuple, overload

import numpy as np

from selfsense.errors import ParameterError

#: Vacuum permittivity (F/m), CODATA 2018.
EPSILON_0 = 8.8541878128e-12
#: Standard gravity (m/s²).
STANDARD_GRAVITY = 9.80665


@overload
def weight(mass: float) -> float: ...
@overload
def weight(mass: np.ndarray) -> float | np.ndarray: ...
def weight(mass: float | np.ndarray) -> float | np.ndarray:
    """Weight in newtons of a mass in kilograms (standard gravity).

    Parameters
    ----------
    mass : float or ndarray
        Mass (kg).

    Returns
    -------
    float or ndarray
        ``mass * 9.80665`` (N).

    Examples
    --------
    >>> round(weight(0.2), 4)
    1.9613
    """
    return (
        np.asarray(mass, dtype=float) * STANDARD_GRAVITY
        if np.ndim(mass)
        else float(mass) * STANDARD_GRAVITY
    )


class QuasiStatic(NamedTuple):
    """Quasi-static outputs of a transducer model (arrays broadcast from the inputs).

    Attributes
    ----------
    capacitance : ndarray
        Capacitance seen at the terminals (F).
    displacement : ndarray
        Output displacement (m): contraction of a Peano-HASEL, expansion of a folded
        HASEL, radial displacement of a DEA's electrode edge, rise of the arm's load,
        extension of the stretch sensor.
    force : ndarray
        Force (N), defined per model (see each model's ``quasi_static``).
    """

    capacitance: np.ndarray
    displacement: np.ndarray
    force: np.ndarray


class Response(NamedTuple):
    """A simulated record (all arrays have the length of ``t``).

    Attributes
    ----------
    t : ndarray
        Time (s).
    voltage : ndarray
        Applied voltage (V).
    load : ndarray
        External load (N, or m for the stretch sensor).
    capacitance : ndarray
        Capacitance (F).
    displacement : ndarray
        Displacement (m).
    """

    t: np.ndarray
    voltage: np.ndarray
    load: np.ndarray
    capacitance: np.ndarray
    displacement: np.ndarray


def validate_params(obj: Any, *, allow_zero: tuple[str, ...] = ()) -> None:
    """Check a parameter dataclass: every number finite and positive.

    Parameters
    ----------
    obj : dataclass instance
        The parameters; booleans, strings and ``None`` are skipped, integers must be ≥ 1.
    allow_zero : tuple of str
        Fields that may also be zero (optional effects that are off at zero).

    Raises
    ------
    ValueError
        Naming the first offending field, e.g. ``PeanoHaselParams.film_thickness must be
        positive and finite, got -1.0``.
    """
    cls = type(obj).__name__
    for f in fields(obj):
        val = getattr(obj, f.name)
        if (
            val is None
            or isinstance(val, (bool, str))
            or not isinstance(val, (int, float, np.number))
        ):
            continue
        if isinstance(val, (int, np.integer)) and not isinstance(val, bool):
            if val < 1:
                raise ParameterError(
                    f"{cls}.{f.name} must be a positive integer, got {val!r}",
                    parameter=f.name,
                    value=val,
                )
            continue
        x = float(val)
        if not math.isfinite(x):
            raise ParameterError(
                f"{cls}.{f.name} must be finite, got {val!r}", parameter=f.name, value=val
            )
        if f.name in allow_zero:
            if x < 0.0:
                raise ParameterError(
                    f"{cls}.{f.name} must be non-negative and finite, got {val!r}",
                    parameter=f.name,
                    value=val,
                )
        elif x <= 0.0:
            raise ParameterError(
                f"{cls}.{f.name} must be positive and finite, got {val!r}",
                parameter=f.name,
                value=val,
            )


_RAMPS: dict[int, np.ndarray] = {}


def _ramp(m: int) -> np.ndarray:
    """``(k + 1) / m`` for k < m: interpolation weights of the samples in a chunk (cached)."""
    r = _RAMPS.get(m)
    if r is None:
        if len(_RAMPS) > 256:
            _RAMPS.clear()
        r = _RAMPS[m] = np.arange(1, m + 1, dtype=float) / m
    return r


def _as_float_array(name: str, x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if not np.isfinite(a).all():
        raise ParameterError(
            f"{name} must be finite", parameter=name, index=int(np.flatnonzero(~np.isfinite(a))[0])
        )
    return a


class Transducer(ABC):
    """Base class of the transducer models.

    Subclasses implement :meth:`quasi_static`, :meth:`initial_state` and two scalar hooks,
    ``_advance(state, v_mean, v2_mean, load, h) -> state`` (one mechanical sub-step of
    ``h`` seconds driven by the mean voltage, the mean squared voltage and the mean load)
    and ``_observe(state) -> (capacitance, displacement)``. :meth:`step` and
    :meth:`simulate` are shared.

    Attributes
    ----------
    load_kind : str
        ``"force"`` (``load`` in N) or ``"displacement"`` (``load`` in m).
    """

    load_kind: ClassVar[str] = "force"

    #: Longest internal mechanical step (s); models override through their parameters.
    max_step: float = 1e-4

    # ------------------------------------------------------------------ quasi-static
    @abstractmethod
    def quasi_static(self, v: Any, load: Any = 0.0) -> QuasiStatic:
        """Quasi-static (slow-drive, long-time) capacitance, displacement and force."""

    def capacitance(self, v: Any, load: Any = 0.0) -> np.ndarray:
        """Quasi-static capacitance (F) at voltage ``v`` (V) and ``load``."""
        return self.quasi_static(v, load).capacitance

    def displacement(self, v: Any, load: Any = 0.0) -> np.ndarray:
        """Quasi-static displacement (m) at voltage ``v`` (V) and ``load``."""
        return self.quasi_static(v, load).displacement

    def force(self, v: Any, load: Any = 0.0) -> np.ndarray:
        """Quasi-static force (N) at voltage ``v`` (V) and ``load``; see ``quasi_static``."""
        return self.quasi_static(v, load).force

    # ------------------------------------------------------------------ dynamics
    @abstractmethod
    def initial_state(self, v: float = 0.0, load: float = 0.0) -> Any:
        """State at rest (quasi-static equilibrium) under voltage ``v`` and ``load``."""

    @abstractmethod
    def _advance(self, state: Any, v_mean: float, v2_mean: float, load: float, h: float) -> Any:
        """One mechanical sub-step of ``h`` seconds (scalar floats)."""

    @abstractmethod
    def _observe(self, state: Any) -> tuple[float, float]:
        """(capacitance in F, displacement in m) of a state."""

    def observe(self, state: Any) -> tuple[float, float]:
        """Capacitance (F) and displacement (m) of a state, without advancing it."""
        return self._observe(state)

    def state_force(self, state: Any, v: float) -> float:
        """Force (N) in a dynamic state at voltage ``v`` (V), without advancing it.

        Same meaning as the ``force`` of :meth:`quasi_static` (per model); away from
        equilibrium it differs from the load, which is what drives the motion.
        """
        raise NotImplementedError  # pragma: no cover

    def step(self, state: Any, v: Any, load: Any, dt: float) -> tuple[Any, Any, Any]:
        """Advance ``state`` over a block of samples.

        Parameters
        ----------
        state
            From :meth:`initial_state` or a previous :meth:`step`.
        v : float or array_like
            Applied voltage (V); ``v[k]`` is held during the k-th sample period.
        load : float or array_like
            External load (N, or m for the stretch sensor), broadcast against ``v``.
        dt : float
            Sample period (s).

        Returns
        -------
        state
            The state at the end of the block.
        capacitance : float or ndarray
            Capacitance (F) at the end of each sample period.
        displacement : float or ndarray
            Displacement (m) at the end of each sample period.

        Notes
        -----
        See the module docstring: the mechanics advance once per chunk of
        ``floor(max_step / dt)`` samples (or several times per sample if ``dt > max_step``)
        and the outputs are linearly interpolated between chunk boundaries.
        """
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ParameterError(
                f"dt must be positive and finite, got {dt!r}", parameter="dt", value=dt
            )
        va = _as_float_array("v", v)
        scalar = va.ndim == 0
        va = va.reshape(-1)
        n = va.size
        if n == 0:
            return state, np.empty(0), np.empty(0)
        const_load = np.ndim(load) == 0
        if const_load:
            l0 = float(load)
            if not math.isfinite(l0):
                raise ParameterError("load must be finite", parameter="load", value=l0)
            la = None
        else:
            la = (
                np.broadcast_to(_as_float_array("load", load), (n,))
                if np.size(load) != 1
                else np.full(n, float(np.ravel(load)[0]))
            )
        hmax = self.max_step
        adv = self._advance
        obs = self._observe
        if dt >= hmax * (1.0 - 1e-12):
            nsub = max(1, math.ceil(dt / hmax - 1e-9))
            h = dt / nsub
            c_out = np.empty(n)
            x_out = np.empty(n)
            vl = va.tolist()
            ll = [l0] * n if la is None else la.tolist()
            for k in range(n):
                vk = vl[k]
                lk = ll[k]
                for _ in range(nsub):
                    state = adv(state, vk, vk * vk, lk, h)
                c_out[k], x_out[k] = obs(state)
        else:
            m = max(1, int(hmax / dt + 1e-9))
            nfull = n // m
            rem = n - nfull * m
            nodes = nfull + (1 if rem else 0)
            inv_m = 1.0 / m
            vm_l: list[float] = []
            v2_l: list[float] = []
            if nfull:
                vb = va[: nfull * m].reshape(nfull, m)
                vm_l = (np.add.reduce(vb, axis=1) * inv_m).tolist()
                v2_l = (np.einsum("ij,ij->i", vb, vb) * inv_m).tolist()
            if rem:
                vr = va[nfull * m :]
                vm_l.append(float(np.add.reduce(vr)) / rem)
                v2_l.append(float(np.dot(vr, vr)) / rem)
            if la is None:
                lm_l = [l0] * nodes
            else:
                lm_l = (
                    (np.add.reduce(la[: nfull * m].reshape(nfull, m), axis=1) * inv_m).tolist()
                    if nfull
                    else []
                )
                if rem:
                    lm_l.append(float(np.add.reduce(la[nfull * m :])) / rem)
            c_nodes = [0.0] * (nodes + 1)
            x_nodes = [0.0] * (nodes + 1)
            c_nodes[0], x_nodes[0] = obs(state)
            hm = m * dt
            for j in range(nfull):
                state = adv(state, vm_l[j], v2_l[j], lm_l[j], hm)
                c_nodes[j + 1], x_nodes[j + 1] = obs(state)
            if rem:
                state = adv(state, vm_l[nfull], v2_l[nfull], lm_l[nfull], rem * dt)
                c_nodes[nodes], x_nodes[nodes] = obs(state)
            # linear interpolation to every sample: full chunks as (nfull, m) ramps
            cn = np.asarray(c_nodes)
            xn = np.asarray(x_nodes)
            c_out = np.empty(n)
            x_out = np.empty(n)
            if nfull:
                ramp = _ramp(m)
                c_out[: nfull * m] = (
                    cn[:nfull, None] + np.diff(cn[: nfull + 1])[:, None] * ramp
                ).reshape(-1)
                x_out[: nfull * m] = (
                    xn[:nfull, None] + np.diff(xn[: nfull + 1])[:, None] * ramp
                ).reshape(-1)
            if rem:
                ramp = _ramp(rem)
                c_out[nfull * m :] = cn[nfull] + (cn[nodes] - cn[nfull]) * ramp
                x_out[nfull * m :] = xn[nfull] + (xn[nodes] - xn[nfull]) * ramp
        if scalar:
            return state, float(c_out[0]), float(x_out[0])
        return state, c_out, x_out

    def simulate(self, t: Any, v: Any, load: Any = 0.0, state: Any = None) -> Response:
        """Simulate a whole record.

        Parameters
        ----------
        t : array_like
            Sample times (s), increasing; uniform spacing uses one :meth:`step` call.
        v : array_like
            Applied voltage at ``t`` (V).
        load : float or array_like
            External load at ``t`` (N, or m for the stretch sensor).
        state : optional
            Initial state; default: quasi-static rest at ``v[0]``, ``load[0]``.

        Returns
        -------
        Response
            Capacitance and displacement at every ``t``. Between samples the drive is taken
            as the mean of its end values (trapezoidal hold).
        """
        ta = _as_float_array("t", t).ravel()
        va = np.broadcast_to(_as_float_array("v", v), ta.shape).astype(float)
        la = np.broadcast_to(_as_float_array("load", load), ta.shape).astype(float)
        if ta.size == 0:
            e = np.empty(0)
            return Response(ta, va, la, e, e.copy())
        dts = np.diff(ta)
        if np.any(dts <= 0):
            raise ParameterError(
                "t must be strictly increasing",
                parameter="t",
                index=int(np.flatnonzero(dts <= 0)[0]) + 1,
            )
        if state is None:
            state = self.initial_state(float(va[0]), float(la[0]))
        c = np.empty(ta.size)
        x = np.empty(ta.size)
        c[0], x[0] = self._observe(state)
        if ta.size == 1:
            return Response(ta, va, la, c, x)
        vmid = 0.5 * (va[1:] + va[:-1])
        lmid = 0.5 * (la[1:] + la[:-1])
        dt0 = float(dts.mean())
        if np.allclose(dts, dt0, rtol=1e-9, atol=0.0):
            _, c[1:], x[1:] = self.step(state, vmid, lmid, dt0)
        else:
            for k in range(dts.size):
                state, c[k + 1], x[k + 1] = self.step(
                    state, float(vmid[k]), float(lmid[k]), float(dts[k])
                )
        return Response(ta, va, la, c, x)

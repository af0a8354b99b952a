"""The closed-loop harness of seed Fig. 1c / 7: a two-Peano-HASEL arm lifting 20 g, a
Trek-like amplifier, and a PID loop closed through the self-sensing path.

Every loop period (``hop`` ADC samples) the harness

1. holds the PID's HV command on the amplifier (command/5000 on the DAC, ×5000 in the
   amplifier, its bandwidth and current limit),
2. steps the arm (``selfsense.transducers.HaselArm``) under that HV, sample by sample,
3. turns the actuator's capacitance into the board's two ADC channels (a
   :class:`SensingSource`),
4. feeds the codes to the fused :class:`~selfsense.pipeline.Pipeline` (detector →
   de-embedding → phasor solve → calibration → 5 Hz low-pass → PID), whose command
   closes the loop.

The plant's true displacement is recorded but never fed back. One
:class:`~selfsense.Board` (``LoopConfig.board``) describes the set-up: the simulator (or the
quasi-static sensing source), the pipeline's de-embedding and solve, the sample rate and the
sensing tone all come from it.

Units: SI. The seed's gains ``KP = 0.045``, ``KI = 0.9``, ``KD = 0.001`` act on a
displacement error in micrometres and give the HV value in volts (the command is then
scaled by 1/5000 for the DAC): 12 mm of error gives 540 V of proportional action and
10.8 kV/s of integral rate, which matches the seed's 100-270 ms rises; in SI the gains
are ``kp = 4.5e4 V/m``, ``ki = 9e5 V/(m s)``, ``kd = 1e3 V s/m``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from selfsense._rates import BoardRates
from selfsense.circuit import Circuit, Supply
from selfsense.sim.config import TrekSupply
from selfsense.solve import forward
from selfsense.transducers import HaselArm, weight

SEED_GAINS = dict(kp=4.5e4, ki=9e5, kd=1e3)  # the seed's 0.045 / 0.9 / 0.001 in SI (see above)


#: The simulator's Trek model's defaults: the quasi-static amplifier shares its gain, range,
#: bandwidth and current limit.
_TREK = TrekSupply()


@dataclass
class Amplifier:
    """A Trek 50/12-like HV amplifier driven from a DAC (quasi-static loop model).

    A closed form per held DAC value (first-order approach, the slew bound ``current_limit /
    C`` on the excursion from the block's start), not the simulator's Trek model
    (:class:`selfsense.sim.TrekSupply`, stepped per substep in the core, with the load the
    network presents): :class:`CircuitPlant` uses that one. The quasi-static paths (Figs. 2-5
    and :class:`QuasiStaticPlant`) keep this one, whose figures are in the docs.

    Attributes
    ----------
    gain : float
        V/V from DAC to HV (5000).
    v_max : float
        Output limit, V.
    bandwidth : float
        Small-signal -3 dB bandwidth, Hz (first order).
    current_limit : float
        Output current limit, A: limits dV/dt to ``current_limit / C`` into the load.
    """

    gain: float = _TREK.gain
    v_max: float = _TREK.v_max
    bandwidth: float = _TREK.bandwidth
    current_limit: float = _TREK.i_limit

    def block(self, v0: float, dac: float, n: int, dt: float, load_c: float) -> np.ndarray:
        """HV over ``n`` samples after the DAC steps to ``dac`` volts from HV ``v0``.

        Parameters
        ----------
        v0 : float
            HV at the start, V.
        dac : float
            DAC voltage held over the block, V.
        n : int
            Samples.
        dt : float
            Sample period, s.
        load_c : float
            Capacitance the amplifier drives, F (for the current limit).

        Returns
        -------
        ndarray
            HV at each sample, V.
        """
        target = min(max(dac * self.gain, 0.0), self.v_max)
        t = (np.arange(n) + 1) * dt
        v = target + (v0 - target) * np.exp(-2 * np.pi * self.bandwidth * t)
        slew = self.current_limit / max(load_c, 1e-15)
        limited = v0 + np.clip(v - v0, -slew * t, slew * t)
        return limited


class SensingSource:
    """The board's two ADC channels for a transducer capacitance trace (quasi-static).

    At each sample the sensing network is taken at its steady state for that sample's
    capacitance (exact forward model of ``selfsense.solve``), which is exact for a
    capacitance that changes slowly against the sensing period; the HV-coupled current
    ``v·dC/dt`` and supply ripple are not in this model (the circuit simulator of
    ``selfsense.sim`` adds them). Then each channel goes through its chain and ADC, with
    white ADC noise.

    Parameters
    ----------
    board : Board, str, path-like, mapping or None
        The set-up (:func:`selfsense.board.resolve`; default: :meth:`Board.seed`): its
        network, supply network, sensing tone, sample rate and both channels' chains.
    noise_codes : float
        ADC noise, codes rms (of each channel's own ADC).
    seed : int
        Noise seed.

    Attributes
    ----------
    board : Board
        The set-up; ``circuit``, ``supply``, ``f``, ``fs``, ``amplitude``, ``chain_vnet``
        and ``chain_vm`` are read from it.
    """

    def __init__(self, board: Any = None, noise_codes: float = 0.5, seed: int = 0):
        from selfsense.board import resolve

        self.board = resolve(board)
        self.noise_codes = float(noise_codes)
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._n = 0

    circuit = property(lambda self: self.board.circuit, doc="The network (``board.circuit``).")
    supply = property(lambda self: self.board.supply, doc="Supply network (``board.supply``).")
    f = property(lambda self: float(self.board.f), doc="Sensing frequency, Hz (``board.f``).")
    fs = property(lambda self: float(self.board.fs), doc="Sample rate, Hz (``board.fs``).")
    amplitude = property(
        lambda self: float(self.board.amplitude), doc="Sensing amplitude at Vnet, V."
    )
    chain_vnet = property(lambda self: self.board.vnet, doc="Vnet chain (``board.vnet``).")
    chain_vm = property(lambda self: self.board.vm, doc="Vm chain (``board.vm``).")

    def block(self, ca: np.ndarray) -> np.ndarray:
        """Codes ``(len(ca), 2)``, columns (Vnet, Vm), for consecutive samples of
        capacitance ``ca`` (F): each channel's ADC-pin voltage (:meth:`Chain.response`,
        level shift, ADC noise) through :meth:`Chain.quantize` (uint16 for ADCs of up to
        16 bits, else uint32)."""
        n = len(ca)
        k = self._n + np.arange(n)
        self._n += n
        f, fs, amp = self.f, self.fs, self.amplitude
        e = np.exp(2j * np.pi * ((f / fs * k) % 1.0))
        vm = forward(ca, self.circuit, self.supply, f, amp).vm
        noise = self._rng.normal(0.0, self.noise_codes, (n, 2)) if self.noise_codes else None
        chains = (self.chain_vnet, self.chain_vm)
        bits = max(c.adc.bits for c in chains)
        out = np.empty((n, 2), np.uint16 if bits <= 16 else np.uint32)
        for col, (chain, v) in enumerate(zip(chains, (amp, vm), strict=True)):
            pin = chain.offset + (chain.response(f) * v * e).real
            if noise is not None:
                pin = pin + noise[:, col] * chain.adc.lsb
            out[:, col] = chain.quantize(pin)
        return out


class QuasiStaticPlant:
    """The arm, the :class:`Amplifier` and a :class:`SensingSource` (fast, quasi-static).

    Parameters
    ----------
    config : LoopConfig
        Rates and the board (``config.board``: the sensing source's network, tone, rate
        and chains).
    arm : HaselArm
        The plant.
    amplifier : Amplifier
        HV amplifier.
    seed : int
        Noise seed.
    """

    def __init__(self, config: LoopConfig, arm: HaselArm, amplifier: Amplifier, seed: int = 0):
        board = config.board
        self.source = SensingSource(board, noise_codes=config.noise_codes, seed=seed)
        self.config, self.arm, self.amplifier = config, arm, amplifier
        self.board = board
        self.hv = 0.0

    def start(self, state, hv: float) -> None:
        """Start at the given HV, V."""
        self.hv = hv

    def period(self, state, dac: float):
        """One loop period: returns ``(codes, state, ca, x, hv)`` at the period's samples."""
        c = self.config
        cap0 = float(self.arm.observe(state)[0])
        hvs = self.amplifier.block(self.hv, dac, c.hop, 1 / c.fs, cap0)
        self.hv = float(hvs[-1])
        state, cap, x = self.arm.step(state, hvs, c.load, 1 / c.fs)
        cap = np.asarray(cap, float)
        return self.source.block(cap), state, cap, np.asarray(x), hvs


def loop_noise(board: Any, noise_codes: float, seed: int = 0) -> Any:
    """The circuit simulator's noise for a loop on ``board``: ``noise_codes`` rms of each
    channel's own ADC LSB at its pin, and the amplifier's 8 nV/√Hz of
    :func:`selfsense.sim.presets.board_noise` (which it equals on the 12-bit boards at
    0.5 codes).

    Parameters
    ----------
    board : Board
        The set-up (its ADCs).
    noise_codes : float
        ADC noise, codes rms.
    seed : int
        Generator seed.

    Returns
    -------
    selfsense.sim.NoiseConfig
    """
    from selfsense.sim import presets

    n = presets.board_noise(seed=seed)
    n.adc_rms = (noise_codes * board.vnet.adc.lsb, noise_codes * board.vm.adc.lsb)  # (Vnet, Vm)
    return n


class CircuitPlant:
    """The arm driven and sensed through the full circuit simulator (:mod:`selfsense.sim`).

    Each loop period: the simulator runs ``hop`` samples with the DAC command held on its
    Trek model and the capacitance trajectory the arm produced over the previous period
    (the arm's mechanics are ≥ 50 ms slow; the one-period lag is 11 ms at 90 Hz and 1 ms at
    1 kHz), and the arm is then stepped under the simulated HV. Codes come out as the
    board's ADC would record them.

    Parameters
    ----------
    config : LoopConfig
        Rates and the board (``config.board``: the simulator's network, supply network,
        clamp, tone, rate and chains; the Trek model drives it).
    arm : HaselArm
        The plant.
    seed : int
        Noise seed of the simulator.
    """

    def __init__(self, config: LoopConfig, arm: HaselArm, seed: int = 0):
        from selfsense._core import Simulator
        from selfsense.sim import SimulationConfig, presets

        noise = loop_noise(config.board, config.noise_codes, seed) if config.noise_codes else None
        self.sim_config = SimulationConfig(
            board=config.board,
            supply=presets.trek(),
            noise=noise if noise is not None else presets.quiet(),
        )
        self.sim = Simulator(self.sim_config.to_dict())
        self.config, self.arm = config, arm
        self.board = config.board
        self._ca: Any = None

    def start(self, state, hv: float) -> None:
        """Settle the network at the arm's state and the given HV, V."""
        cap = float(self.arm.observe(state)[0])
        self._ca = np.full(self.config.hop, cap)
        self.sim.settle(hv / 5000.0, cap, math.inf)

    def period(self, state, dac: float):
        """One loop period: returns ``(codes, state, ca, x, hv)`` at the period's samples."""
        c = self.config
        n = c.hop
        codes, internals = self.sim.process(n, np.full(n, dac), self._ca, None, True)
        hv = np.asarray(internals["vhv"])
        state, cap, x = self.arm.step(state, hv, c.load, 1 / c.fs)
        self._ca = np.asarray(cap, float)
        return codes, state, self._ca, np.asarray(x), hv


#: Loop rate of the seed's firmware, Hz (the default hop is ``round(fs / LOOP_RATE)``).
LOOP_RATE = 90.0
#: Sensing cycles per window of the seed's loop (the default window is 12 cycles).
WINDOW_CYCLES = 12


@dataclass
class LoopConfig(BoardRates):
    """The board, loop rates and controller settings of the loop (SI units).

    The defaults are the seed's: the seed board (:meth:`Board.seed`: 40 kHz ADC, 1 kHz
    sensing sine), a 90 Hz loop (444-sample hop) on 480-sample windows (12 cycles), a 5 Hz
    first-order low-pass on the sensed displacement, the seed's gains, 20 g on the arm.

    Parameters
    ----------
    board : Board, str, path-like, mapping or None
        The set-up (:func:`selfsense.board.resolve`: a :class:`~selfsense.Board`, a preset
        name, a board file or a dict; default :meth:`Board.seed`). The sample rate, the
        sensing tone, the network, the supply network and both channels' chains of the
        plant's sensing and of the loop's pipeline are all this board's; ``fs`` and ``f``
        are read from it.
    window_length : int, optional
        Demodulation window, samples (default: whole sensing cycles, at least 12 and at
        least the hop: 480 on the seed board).
    hop : int, optional
        Samples per loop period (the loop runs at ``fs / hop``; default
        ``round(fs / 90)``, the seed's 90 Hz loop, at most ``window_length``).
    window : str
        Window function of the detector.
    filter_cutoff : float
        Low-pass on the sensed displacement, Hz.
    gains : dict
        ``kp`` (V/m), ``ki`` (V/(m s)), ``kd`` (V s/m).
    hv_max : float
        Command limit, V.
    load : float
        Weight on the arm, N.
    noise_codes : float
        ADC noise, codes rms.
    plant : {"circuit", "quasi-static"}
        How the ADC streams are made: ``"circuit"`` (default: the full time-domain
        simulator :mod:`selfsense.sim` on the board: charge-form transducer, Zener clamp,
        Trek supply model with its slew and current limits, HV-coupled current, chain
        low-pass and ADC; the arm sees the simulated HV) or ``"quasi-static"``
        (:class:`SensingSource`: the exact steady-state network per sample).
    """

    board: Any = None
    window_length: int = None  # type: ignore[assignment]  # None: from the board's rates
    hop: int = None  # type: ignore[assignment]  # None: from the board's rates
    window: str = "hann"
    filter_cutoff: float = 5.0
    gains: dict[str, float] = field(default_factory=lambda: dict(SEED_GAINS))
    hv_max: float = 6000.0
    load: float = field(default_factory=lambda: weight(0.02))
    noise_codes: float = 0.5
    plant: str = "circuit"

    def __post_init__(self) -> None:
        from selfsense.board import resolve

        self.board = resolve(self.board)
        per_cycle = self.fs / self.f
        if self.hop is None:
            self.hop = max(1, round(self.fs / LOOP_RATE))
            if self.window_length is not None:
                self.hop = min(self.hop, int(self.window_length))
        if self.window_length is None:
            # whole sensing cycles, at least 12, spanning the hop (the pipeline needs
            # hop <= window_length)
            cycles = max(WINDOW_CYCLES, math.ceil(self.hop / per_cycle))
            self.window_length = max(2, int(self.hop), round(cycles * per_cycle))

    @classmethod
    def upgrade(cls, **changes: Any) -> LoopConfig:
        """The seed's proposed upgrade: the upgrade board (:meth:`Board.upgrade`: 1 MHz ADC,
        10 kHz sine, 16-bit converters), 1 kHz loop and updates, with the sensed
        displacement low-passed at 50 Hz instead of 5 Hz (the faster updates carry less
        noise per unit bandwidth, so the filter can open up). The plant is the
        quasi-static one: at a 10 kHz tone the simulated Trek amplifier's 20 kHz output
        bandwidth makes the supply differ from the solver's Supply model, which biases the
        circuit plant by 3-8 % (``docs/closed-loop.md``); pass ``plant="circuit"`` to see it.

        Parameters
        ----------
        **changes
            Fields to change (e.g. ``board=`` a variant of the upgrade board, ``plant=``).
        """
        from selfsense.board import Board

        kw: dict[str, Any] = dict(
            board=Board.upgrade(),
            window_length=1000,
            hop=1000,
            window="rect",
            filter_cutoff=50.0,
            plant="quasi-static",
        )
        kw.update(changes)
        return cls(**kw)

    @property
    def dt(self) -> float:
        """Loop period, s."""
        return self.hop / self.fs


@dataclass
class LoopResult:
    """Logged signals of a closed-loop run, one value per loop period.

    Attributes
    ----------
    t : ndarray
        Time, s.
    reference : ndarray
        Setpoint, m.
    displacement : ndarray
        The plant's true displacement, m (never fed back).
    estimate : ndarray
        Self-sensed, filtered displacement the PID saw, m.
    hv : ndarray
        HV at the end of each period, V.
    ca : ndarray
        Self-sensed capacitance, F.
    ca_true : ndarray
        True capacitance at the end of the period, F.
    wall_time : float
        Seconds the simulation took.
    """

    t: np.ndarray
    reference: np.ndarray
    displacement: np.ndarray
    estimate: np.ndarray
    hv: np.ndarray
    ca: np.ndarray
    ca_true: np.ndarray
    wall_time: float = math.nan


class ClosedLoop:
    """The arm, amplifier and sensing path, closed by a :class:`~selfsense.pipeline.Pipeline`.

    The plant's sensing (simulator or :class:`SensingSource`) and the loop's pipeline are
    built from one board, ``self.config.board``.

    Parameters
    ----------
    config : LoopConfig
        The board, rates and controller.
    arm : HaselArm, optional
        The plant (default: the seed's two-Peano-HASEL arm).
    circuit, supply : Circuit, Supply, optional
        Change the board's network or supply network (both the plant's and the
        pipeline's); ``self.config`` is then a copy of ``config`` with that board.
    calibration : Calibration, optional
        Ca → displacement map; fitted with :meth:`calibrate` when not given.
    amplifier : Amplifier, optional
        HV amplifier model (quasi-static plant).
    board : Board, str, path-like or mapping, optional
        The set-up, instead of ``config.board`` (``self.config`` is then a copy of
        ``config`` with this board).
    """

    def __init__(
        self,
        config: LoopConfig | None = None,
        arm: HaselArm | None = None,
        circuit: Circuit | None = None,
        supply: Supply | None = None,
        calibration: Any = None,
        amplifier: Amplifier | None = None,
        board: Any = None,
    ):
        import dataclasses

        from selfsense.board import resolve

        config = config or LoopConfig(board=board)
        b = resolve(board) if board is not None else config.board
        changes = {k: v for k, v in (("circuit", circuit), ("supply", supply)) if v is not None}
        if changes:
            b = b.replace(**changes)
        if b is not config.board:
            config = dataclasses.replace(config, board=b)
        self.config = config
        self.arm = arm or HaselArm()
        self.amplifier = amplifier or Amplifier()
        self.calibration = calibration

    @property
    def board(self) -> Any:
        """The set-up of the plant and the pipeline (``config.board``)."""
        return self.config.board

    @property
    def circuit(self) -> Circuit:
        """The board's network."""
        return self.config.board.circuit

    @property
    def supply(self) -> Supply:
        """The board's supply network."""
        return self.config.board.supply

    def _plant(self, seed: int = 0):
        if self.config.plant == "circuit":
            return CircuitPlant(self.config, self.arm, seed)
        if self.config.plant != "quasi-static":
            raise ValueError(
                f"plant must be 'quasi-static' or 'circuit', got {self.config.plant!r}"
            )
        return QuasiStaticPlant(self.config, self.arm, self.amplifier, seed)

    def pipeline(self, with_pid: bool = True, with_filter: bool | None = None):
        """The loop's fused pipeline on the board (``build_pipeline(board=...)``).

        Parameters
        ----------
        with_pid : bool
            Include the PID (gains, ``0 <= command <= hv_max``).
        with_filter : bool, optional
            Include the calibration and the low-pass (default: with the PID).

        Returns
        -------
        selfsense._core.Pipeline
        """
        from selfsense.pipeline import build_pipeline

        c = self.config
        pid = None
        if with_pid:
            pid = dict(c.gains, out_min=0.0, out_max=c.hv_max, int_min=0.0, int_max=c.hv_max)
        filt = with_pid if with_filter is None else with_filter
        return build_pipeline(
            board=c.board,
            window_length=c.window_length,
            hop=c.hop,
            calibration=self.calibration if (with_pid or filt) else None,
            filter_cutoff=c.filter_cutoff if filt else None,
            pid=pid,
            window=c.window,
        )

    def calibrate(self, duration: float = 40.0, form: str = "poly2", seed: int = 1):
        """Open-loop characterisation (seed Fig. 7a-c): a slow HV sine 0 → hv_max → 0 with
        rising amplitude, self-sensed Ca against the true displacement, fitted by
        :func:`selfsense.calibration.fit`.

        Parameters
        ----------
        duration : float
            Length of the characterisation run, s.
        form : str
            Calibration form (``"poly2"`` as in the seed).
        seed : int
            Noise seed.

        Returns
        -------
        Calibration
            Also stored as ``self.calibration``.
        """
        from selfsense.calibration import fit
        from selfsense.pipeline import records

        c = self.config
        plant = self._plant(seed)
        pipe = self.pipeline(with_pid=False)
        periods = int(duration / c.dt)
        t = np.arange(periods) * c.dt
        hv_cmd = (
            c.hv_max * 0.5 * (1 - np.cos(2 * np.pi * 0.1 * t)) * np.minimum(1.0, 0.3 + t / duration)
        )
        state = self.arm.initial_state(0.0, c.load)
        plant.start(state, 0.0)
        ca_hat, x_true = [], []
        for k in range(periods):
            codes, state, cap, x, _ = plant.period(state, hv_cmd[k] / self.amplifier.gain)
            r = records(pipe.process(codes))
            if len(r["ca"]) and np.isfinite(r["ca"][-1]):
                ca_hat.append(r["ca"][-1])
                x_true.append(float(x[-1]))
        self.calibration = fit(np.asarray(ca_hat), np.asarray(x_true), form)
        return self.calibration

    def relay_tune(
        self,
        level: float = 0.014,
        amplitude: float = 400.0,
        duration: float = 8.0,
        seed: int = 5,
        rule: str = "tyreus-luyben",
        hysteresis: float = 2e-4,
    ) -> dict[str, float]:
        """Relay auto-tuning (Åström-Hägglund) through the self-sensing path.

        The PID is replaced by a relay around the operating point's voltage: the HV steps
        ``±amplitude`` whenever the self-sensed, filtered displacement leaves
        ``level ± hysteresis`` (the band keeps sensing noise from chattering the relay).
        The loop settles into a limit cycle whose amplitude ``a`` and period ``Tu`` give
        the ultimate gain ``Ku = 4·amplitude / (π·sqrt(a² − hysteresis²))``; the gains
        follow from ``rule``.

        Parameters
        ----------
        level : float
            Operating point, m.
        amplitude : float
            Relay amplitude, V.
        duration : float
            Length of the relay experiment, s (the last half is analysed).
        seed : int
            Noise seed.
        rule : {"tyreus-luyben", "ziegler-nichols"}
            Tuning rule.
        hysteresis : float
            Relay band half-width, m.

        Returns
        -------
        dict
            ``kp`` (V/m), ``ki`` (V/(m s)), ``kd`` (V s/m), and ``ku``, ``tu`` (s).
        """
        from selfsense.pipeline import records

        if self.calibration is None:
            self.calibrate()
        c = self.config
        plant = self._plant(seed)
        # sensing, calibration and the loop's filter; the relay replaces the PID
        pipe = self.pipeline(with_pid=False, with_filter=True)
        vb = float(self.arm.voltage_for_displacement(level, c.load))
        state = self.arm.initial_state(vb, c.load)
        plant.start(state, vb)
        est, high = level, True
        periods = int(duration / c.dt)
        y = np.full(periods, np.nan)
        for k in range(periods):
            if est < level - hysteresis:
                high = True
            elif est > level + hysteresis:
                high = False
            cmd = vb + amplitude if high else vb - amplitude
            codes, state, _, _, _ = plant.period(state, cmd / self.amplifier.gain)
            r = records(pipe.process(codes))
            if len(r["x_filtered"]) and math.isfinite(r["x_filtered"][-1]):
                est = float(r["x_filtered"][-1])
            y[k] = est
        tail = y[periods // 2 :]
        tail = tail[np.isfinite(tail)]
        s = np.sign(tail - np.mean(tail))
        ups = np.flatnonzero((s[1:] > 0) & (s[:-1] <= 0))
        if len(ups) < 3:
            raise RuntimeError("relay_tune: no sustained oscillation; raise amplitude or duration")
        tu = float(np.mean(np.diff(ups))) * c.dt
        a = float(np.ptp(tail)) / 2
        if a <= hysteresis:
            raise RuntimeError(
                "relay_tune: oscillation within the hysteresis band; lower hysteresis"
            )
        ku = 4 * amplitude / (math.pi * math.sqrt(a * a - hysteresis * hysteresis))
        if rule == "tyreus-luyben":
            kp, ti, td = ku / 2.2, 2.2 * tu, tu / 6.3
        elif rule == "ziegler-nichols":
            kp, ti, td = 0.6 * ku, tu / 2, tu / 8
        else:
            raise ValueError(f"rule must be 'tyreus-luyben' or 'ziegler-nichols', got {rule!r}")
        return dict(kp=kp, ki=kp / ti, kd=kp * td, ku=ku, tu=tu)

    def run(
        self,
        reference: Callable[[np.ndarray], np.ndarray] | np.ndarray,
        duration: float | None = None,
        seed: int = 2,
    ) -> LoopResult:
        """Close the loop on ``reference`` and log every period.

        Parameters
        ----------
        reference : callable or ndarray
            ``r(t)`` in m for t in s, or one value per loop period.
        duration : float, optional
            Seconds (needed for a callable).
        seed : int
            Noise seed.

        Returns
        -------
        LoopResult
        """
        from selfsense.pipeline import records

        if self.calibration is None:
            self.calibrate()
        c = self.config
        if callable(reference):
            if duration is None:
                raise ValueError("duration is needed with a callable reference")
            periods = int(round(duration / c.dt))
            r = np.asarray(reference(np.arange(periods) * c.dt), float)
        else:
            r = np.asarray(reference, float)
            periods = len(r)
        plant = self._plant(seed)
        pipe = self.pipeline(with_pid=True)
        x0 = float(r[0])
        v0 = float(self.arm.voltage_for_displacement(x0, c.load))
        state = self.arm.initial_state(v0, c.load)
        plant.start(state, v0)
        log = {k: np.full(periods, np.nan) for k in ("disp", "est", "hv", "ca", "ca_true")}
        # start in steady state: prime the detector and the filter at the starting point and
        # hand the operating point's voltage to the integrator (bumpless start)
        pipe.setpoint = x0
        pipe.integral = v0
        for _ in range(-(-c.window_length // c.hop)):
            codes, state, _, _, _ = plant.period(state, v0 / self.amplifier.gain)
            pipe.process(codes)
        t0 = time.perf_counter()
        for k in range(periods):
            pipe.setpoint = float(r[k])
            cmd = pipe.command if math.isfinite(pipe.command) else v0
            codes, state, cap, x, hvs = plant.period(state, cmd / self.amplifier.gain)
            rec = records(pipe.process(codes))
            log["disp"][k] = float(x[-1])
            log["hv"][k] = float(hvs[-1])
            log["ca_true"][k] = float(cap[-1])
            if len(rec["ca"]):
                log["est"][k] = rec["x_filtered"][-1]
                log["ca"][k] = rec["ca"][-1]
        wall = time.perf_counter() - t0
        return LoopResult(
            np.arange(periods) * c.dt,
            r,
            log["disp"],
            log["est"],
            log["hv"],
            log["ca"],
            log["ca_true"],
            wall,
        )

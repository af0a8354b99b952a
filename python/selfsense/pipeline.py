"""The fused real-time pipeline, configured from the objects the rest of selfsense builds.

:func:`build_pipeline` turns a :class:`~selfsense.Circuit`, a :class:`~selfsense.Supply`,
measurement chains, a fitted calibration and PID gains into one
:class:`selfsense._core.Pipeline`, validated once, that maps two-channel ADC codes to the
HV command window by window (see ``crates/selfsense-core/src/pipeline.rs``).
:class:`PipelineBatch` runs many of them (an array of actuators) in parallel.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from selfsense._core import CalibrationMap, Pipeline, PipelineBatch
from selfsense.errors import ParameterTypeError

__all__ = ["FIELDS", "RECORD_DTYPE", "Pipeline", "PipelineBatch", "build_pipeline", "records"]

#: The numpy structured dtype of the records ``Pipeline.process`` returns (fields
#: ``vnet``, ``vm`` complex128; ``ca``, ``rs``, ``rp``, ``x``, ``x_filtered``, ``command``,
#: ``setpoint`` float64; ``solve_status``, ``pid_flags`` uint8; ``calibration_overflow``
#: bool; ``faults`` uint16).
RECORD_DTYPE: np.dtype = Pipeline.RECORD_DTYPE

#: Names of the fields of a pipeline record array.
FIELDS: tuple[str, ...] = tuple(Pipeline.FIELDS)


def build_pipeline(
    f: float | None = None,
    fs: float | None = None,
    window_length: int | None = None,
    hop: int | None = None,
    *,
    board: Any = None,
    circuit: Any = None,
    supply: Any = None,
    method: str | None = None,
    estimate: str | None = None,
    chain_vnet: Any = None,
    chain_vm: Any = None,
    calibration: Any = None,
    filter_cutoff: float | None = None,
    pid: Mapping[str, Any] | None = None,
    algorithm: str | None = None,
    window: str | tuple[str, float] | None = None,
    extra_tones: tuple[float, ...] = (),
    health: Any = None,
) -> Pipeline:
    """Build a validated real-time pipeline for one actuator.

    Parameters
    ----------
    f : float, optional
        Sensing frequency, Hz (default ``board.f``).
    fs : float, optional
        ADC sample rate, Hz (default ``board.fs``).
    window_length : int, optional
        Demodulation window, samples (default: ten sensing cycles, ``round(10 fs / f)``).
    hop : int, optional
        Samples per update (default ``window_length``); the loop runs at ``fs / hop`` Hz.
    board : selfsense.Board, str or path, optional
        The set-up (a :class:`~selfsense.Board`, a preset name or a board file): the
        tone, the sample rate, the network, the supply and both channels' chains, so that
        the pipeline takes the board's ADC codes in (Vnet, Vm) order. Explicit ``f``,
        ``fs``, ``circuit``, ``supply``, ``chain_vnet`` or ``chain_vm`` override its parts
        (e.g. a fitted circuit).
    circuit : selfsense.Circuit, optional
        Rm, Ct, Rs, Rp (ohm, farad); ``rp=None`` is a lossless dielectric. Required without
        a board.
    supply : selfsense.Supply, optional
        The HV supply's output network (ohm, ohm, farad). Required without a board.
    method : {"phasor", "a1_exact", "a1", "a1_printed"}, optional
        Capacitance solver (the core's default: ``"phasor"``).
    estimate : {"rs", "rp"}, optional
        Second unknown of the phasor solve (default ``"rs"``).
    chain_vnet, chain_vm : selfsense.chain.Chain, optional
        Each channel's analogue chain and ADC, de-embedded before the solve (None: the
        samples are volts at the network).
    calibration : selfsense.calibration.Calibration or CalibrationMap, optional
        Capacitance (F) → controlled variable (e.g. displacement, m).
    filter_cutoff : float, optional
        First-order low-pass on the controlled variable, Hz (the seed: 5 Hz).
    pid : mapping, optional
        ``kp``, ``ki``, ``kd`` and any other :class:`selfsense.Pid` keyword (``out_min``,
        ``out_max``, ``tf``, ...); ``dt`` is the update period.
    algorithm : {"iq", "goertzel", "iq_f32", "iq_q15"}, optional
        Demodulator (default ``"iq"``); ``"iq_f32"`` and ``"iq_q15"`` are the kernels made
        for microcontrollers (``f32`` sums; exact integer sums of int16 codes, which must
        then be the input), see :class:`selfsense.demod.PhaseDetector`.
    window : str or tuple, optional
        Window name or ``("kaiser", beta)`` (default :data:`selfsense.board.DEFAULT_WINDOW`,
        Hann; it says why).
    extra_tones : tuple of float
        Further simultaneous sensing tones, Hz: with any, ``Rs``, ``Ca`` and ``Rp`` are
        identified jointly per window (``selfsense.identify``), exposing electrode
        degradation and dielectric breakdown; ``method`` must be ``"phasor"``. A record's
        ``rs`` (``rp``) is then NaN where the window's data do not determine it
        (:class:`selfsense.identify.ParamStatus`; its ``ca`` keeps its status).
    health : selfsense.health.HealthConfig or mapping, optional
        Switch the health monitor on with these thresholds: every record then carries a
        fault word (``process(...)["faults"]``, :class:`selfsense.health.Fault`) and,
        under control, the configured faults ramp the HV command to zero.

    Returns
    -------
    selfsense._core.Pipeline
        Call ``process(codes)`` per block; set ``setpoint``; read ``command``.
    """
    from selfsense.board import DEFAULT_WINDOW, fill, require

    f, fs, circuit, supply, chain_vnet, chain_vm, window_length = fill(
        board,
        f=f,
        fs=fs,
        circuit=circuit,
        supply=supply,
        chain_vnet=chain_vnet,
        chain_vm=chain_vm,
        window_length=window_length,
    ).values()
    require("build_pipeline", f=f, fs=fs, circuit=circuit, supply=supply)
    assert f is not None and fs is not None  # (for the type checker: require raised otherwise)
    if window_length is None:
        from selfsense.board import default_window

        window_length = default_window(fs, f)
    cal = calibration
    if health is not None and not isinstance(health, Mapping):
        health = health.to_dict()  # a selfsense.health.HealthConfig
    if cal is not None and not isinstance(cal, CalibrationMap):
        from selfsense.calibration import check_unit

        # a selfsense.calibration.Calibration (or an object with its .core): its input
        # unit must be (or convert to) the pipeline's farads
        if hasattr(cal, "input_unit"):
            cal = check_unit(cal, "F")
        cal = cal.core
    # options left at None take the core's defaults (one place: the binding's signature)
    options: dict[str, Any] = {
        k: v
        for k, v in (
            ("method", method),
            ("estimate", estimate),
            ("algorithm", algorithm),
            ("window", DEFAULT_WINDOW if window is None else window),
        )
        if v is not None
    }
    return Pipeline(
        float(f),
        float(fs),
        window_length,
        hop,
        circuit=circuit,
        supply=supply,
        chain_vnet=chain_vnet,
        chain_vm=chain_vm,
        calibration=cal,
        filter_cutoff=filter_cutoff,
        pid=dict(pid) if pid is not None else None,
        extra_tones=[float(f) for f in extra_tones],
        health=dict(health) if health is not None else None,
        **options,
    )


def records(rec: np.ndarray) -> dict[str, np.ndarray]:
    """The fields of a record array from ``Pipeline.process`` as a dict of columns.

    ``Pipeline.process`` returns a numpy structured array (dtype :data:`RECORD_DTYPE`), so
    ``pipe.process(x)["ca"]`` works directly; this function remains for code that wants a
    plain ``dict``.

    Parameters
    ----------
    rec : ndarray, shape (m,) or (actuators, m), dtype RECORD_DTYPE
        Records.

    Returns
    -------
    dict of str to ndarray
        ``vnet``, ``vm`` (complex phasors at the chain input, V), ``ca`` (F), ``rs``, ``rp``
        (ohm), ``x``, ``x_filtered`` (calibrated variable), ``command``, ``setpoint``,
        ``solve_status`` (uint8, :class:`selfsense.SolveStatus` codes), ``pid_flags``
        (uint8, :class:`selfsense.PidFlags`), ``calibration_overflow`` (bool: the
        calibration map's value overflowed for the window's Ca, ``x`` is NaN) and
        ``faults`` (uint16 fault word, :class:`selfsense.health.Fault`; 0 without a health
        monitor); each of the shape of ``rec``.
    """
    r = np.asarray(rec)
    if r.dtype.names is None or not set(FIELDS) <= set(r.dtype.names):
        raise ParameterTypeError(
            f"rec: expected the structured records of Pipeline.process (dtype "
            f"RECORD_DTYPE), got an array of dtype {r.dtype}",
            parameter="rec",
        )
    return {name: r[name] for name in FIELDS}

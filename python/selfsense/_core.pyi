"""Typed surface of the Rust extension ``selfsense._core`` (hand-written; kept in step with
``crates/selfsense-py`` by ``tests/test_stubs.py``). Units are SI."""

from collections.abc import Sequence
from typing import Any, Literal, Self, final

import numpy as np
import numpy.typing as npt

# the exception hierarchy lives in selfsense.errors; the binding raises those very classes
from selfsense.errors import AllocationError as AllocationError
from selfsense.errors import NonPhysicalError as NonPhysicalError
from selfsense.errors import OverflowRangeError as OverflowRangeError
from selfsense.errors import ParameterError as ParameterError
from selfsense.errors import ParameterTypeError as ParameterTypeError
from selfsense.errors import SelfsenseError as SelfsenseError
from selfsense.errors import ShapeError as ShapeError
from selfsense.errors import StateError as StateError
from selfsense.errors import UnknownNameError as UnknownNameError

__version__: str
__all__ = [
    "AllocationError",
    "Biquad",
    "CALIBRATION_MAX_KNOTS",
    "CALIBRATION_MAX_ORDER",
    "CalibrationMap",
    "FAULT_BITS",
    "LowPass1",
    "NonPhysicalError",
    "OverflowRangeError",
    "PID_FLAGS",
    "ParameterError",
    "ParameterTypeError",
    "PhaseDetector",
    "Pid",
    "Pipeline",
    "PipelineBatch",
    "STATE_VERSION",
    "SelfsenseError",
    "ShapeError",
    "Simulator",
    "StateError",
    "UnknownNameError",
    "__version__",
    "adc_quantize",
    "adc_volts",
    "chain_deembed",
    "chain_response",
    "fit_status_names",
    "forward",
    "health_defaults",
    "identify_impedance",
    "solve_array",
    "solve_scalar",
    "solve_status_names",
    "validate_chain",
    "validate_circuit",
    "validate_supply",
]
#: Checkpoint format version written (and the newest read) by this build.
STATE_VERSION: int

_Samples = (
    npt.NDArray[np.int16]
    | npt.NDArray[np.uint16]
    | npt.NDArray[np.int32]
    | npt.NDArray[np.uint32]
    | npt.NDArray[np.float32]
    | npt.NDArray[np.float64]
)
_Window = str | tuple[str, float] | npt.ArrayLike

@final
class PhaseDetector:
    def __new__(
        cls,
        f: float,
        fs: float,
        window_length: int,
        hop: int | None = None,
        channels: int | None = None,
        algorithm: Literal["iq", "goertzel"] | None = None,
        window: _Window | None = None,
    ) -> Self: ...
    def process(
        self, x: _Samples | Sequence[_Samples] | npt.ArrayLike
    ) -> npt.NDArray[np.complex128]: ...
    def outputs_for(self, n: int) -> int: ...
    def window_start(self, k: int) -> int: ...
    def reset(self) -> None: ...
    @property
    def samples_seen(self) -> int: ...
    @property
    def windows_emitted(self) -> int: ...
    @property
    def f(self) -> float: ...
    @property
    def fs(self) -> float: ...
    @property
    def window_length(self) -> int: ...
    @property
    def hop(self) -> int: ...
    @property
    def channels(self) -> int: ...
    @property
    def algorithm(self) -> str: ...
    @property
    def window(self) -> str: ...
    def checkpoint(self) -> bytes: ...
    def restore(self, state: bytes | bytearray | memoryview) -> None: ...
    def __getstate__(self) -> bytes: ...
    def __setstate__(self, state: bytes) -> None: ...
    def __getnewargs_ex__(self) -> tuple[tuple[Any, ...], dict[str, Any]]: ...

@final
class Pid:
    def __new__(
        cls,
        kp: float,
        ki: float,
        kd: float,
        dt: float,
        *,
        tf: float = 0.0,
        b: float = 1.0,
        c: float = 0.0,
        out_min: float = ...,
        out_max: float = ...,
        int_min: float = ...,
        int_max: float = ...,
        slew: float = ...,
        anti_windup: Literal["conditional", "back_calculation", "none"] = "conditional",
        tt: float | None = None,
    ) -> Self: ...
    def step(
        self, setpoint: float, measurement: float, feedforward: float = 0.0, dt: float | None = None
    ) -> float: ...
    def run(
        self,
        setpoint: float | npt.ArrayLike,
        measurement: npt.ArrayLike,
        feedforward: float | npt.ArrayLike | None = None,
        dt: float | npt.ArrayLike | None = None,
        terms: bool = True,
        out: npt.NDArray[np.float64] | None = None,
    ) -> dict[str, Any]: ...
    @property
    def terms(self) -> tuple[float, float, float, float, float, int]: ...
    @property
    def flags(self) -> int: ...
    @property
    def integral(self) -> float: ...
    @integral.setter
    def integral(self, value: float) -> None: ...
    def set_manual(self, u: float) -> None: ...
    def set_auto(self) -> None: ...
    @property
    def manual(self) -> bool: ...
    def reset(self) -> None: ...
    def checkpoint(self) -> bytes: ...
    def restore(self, state: bytes | bytearray | memoryview) -> None: ...
    def __getstate__(self) -> bytes: ...
    def __setstate__(self, state: bytes) -> None: ...
    def __getnewargs_ex__(self) -> tuple[tuple[Any, ...], dict[str, Any]]: ...

@final
class LowPass1:
    def __new__(cls, cutoff: float, dt: float) -> Self: ...
    def step(self, x: float, dt: float | None = None) -> float: ...
    def process(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    @property
    def value(self) -> float: ...
    @value.setter
    def value(self, y: float) -> None: ...
    @property
    def cutoff(self) -> float: ...
    @property
    def dt(self) -> float: ...
    def reset(self) -> None: ...
    def checkpoint(self) -> bytes: ...
    def restore(self, state: bytes | bytearray | memoryview) -> None: ...
    def __getstate__(self) -> bytes: ...
    def __setstate__(self, state: bytes) -> None: ...
    def __getnewargs_ex__(self) -> tuple[tuple[Any, ...], dict[str, Any]]: ...

@final
class Biquad:
    def __new__(cls, b: Sequence[float], a: Sequence[float]) -> Self: ...
    @staticmethod
    def lowpass(f0: float, q: float, fs: float) -> Biquad: ...
    @staticmethod
    def highpass(f0: float, q: float, fs: float) -> Biquad: ...
    @staticmethod
    def bandpass(f0: float, q: float, fs: float) -> Biquad: ...
    @staticmethod
    def notch(f0: float, q: float, fs: float) -> Biquad: ...
    @property
    def coefficients(self) -> tuple[list[float], list[float]]: ...
    def step(self, x: float) -> float: ...
    def process(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    def reset(self) -> None: ...
    def checkpoint(self) -> bytes: ...
    def restore(self, state: bytes | bytearray | memoryview) -> None: ...
    def __getstate__(self) -> bytes: ...
    def __setstate__(self, state: bytes) -> None: ...
    def __getnewargs_ex__(self) -> tuple[tuple[Any, ...], dict[str, Any]]: ...

# --- capacitance solve (crates/selfsense-py/src/solve.rs); the public API is selfsense.solve
def validate_circuit(rm: float, ct: float, rs: float, rp: float) -> None: ...
def validate_supply(rps: float, rpp: float, cf: float) -> None: ...
def solve_status_names() -> list[str]: ...
def forward(
    ca: npt.NDArray[np.float64],
    rm: float,
    ct: float,
    rs: float,
    rp: float,
    rps: float,
    rpp: float,
    cf: float,
    f: float,
    vnet: tuple[float, float],
) -> list[npt.NDArray[np.complex128]]: ...
def solve_scalar(
    vnet: tuple[float, float],
    vm: tuple[float, float],
    rm: float,
    ct: float,
    rs: float,
    rps: float,
    rpp: float,
    cf: float,
    f: float,
    method: str,
    estimate: str,
) -> tuple[float, float, float, float]: ...
def solve_array(
    vnet: npt.NDArray[np.complex128],
    vm: npt.NDArray[np.complex128],
    rm: float,
    ct: float,
    rs: float,
    rps: float,
    rpp: float,
    cf: float,
    f: float,
    method: str,
    estimate: str,
    full: bool,
) -> Any: ...

# --- calibration maps (crates/selfsense-py/src/calibrate.rs); fitting is selfsense.calibration
CALIBRATION_MAX_ORDER: int
CALIBRATION_MAX_KNOTS: int

@final
class CalibrationMap:
    """A calibration map evaluated in the core: polynomial, exponential or monotone cubic."""
    @staticmethod
    def polynomial(
        coeffs: npt.ArrayLike, centre: float = 0.0, scale: float = 1.0
    ) -> CalibrationMap: ...
    @staticmethod
    def exponential(
        a: float, b: float, c: float, centre: float = 0.0, scale: float = 1.0
    ) -> CalibrationMap: ...
    @staticmethod
    def monotone(
        x: npt.ArrayLike, y: npt.ArrayLike, slopes: npt.ArrayLike | None = None
    ) -> CalibrationMap: ...
    def __call__(self, x: float | npt.ArrayLike) -> Any: ...
    @property
    def kind(self) -> Literal["polynomial", "exponential", "monotone"]: ...
    @property
    def params(self) -> dict[str, Any]: ...
    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]: ...

# --- the fused pipeline (crates/selfsense-py/src/pipeline.rs); build it with selfsense.pipeline
#: A structured array of pipeline records, dtype ``Pipeline.RECORD_DTYPE`` (packed, itemsize
#: 93): ``vnet``, ``vm`` complex128; ``ca``, ``rs``, ``rp``, ``x``, ``x_filtered``,
#: ``command``, ``setpoint`` float64; ``solve_status``, ``pid_flags`` uint8;
#: ``calibration_overflow`` bool; ``faults`` uint16.
_Records = np.ndarray[tuple[int, ...], np.dtype[np.void]]

@final
class Pipeline:
    FIELDS: list[str]
    RECORD_DTYPE: np.dtype[np.void]
    def __new__(
        cls,
        f: float,
        fs: float,
        window_length: int,
        hop: int | None = None,
        *,
        circuit: tuple[float, float, float, float],
        supply: tuple[float, float, float],
        method: str = "phasor",
        estimate: str = "rs",
        chain_vnet: tuple[float, float, float, float, float, int, float, float] | None = None,
        chain_vm: tuple[float, float, float, float, float, int, float, float] | None = None,
        calibration: CalibrationMap | None = None,
        filter_cutoff: float | None = None,
        pid: dict[str, Any] | None = None,
        algorithm: str = "iq",
        window: str | tuple[str, float] | None = None,
        extra_tones: Sequence[float] = ...,
        health: dict[str, Any] | None = None,
    ) -> Self: ...
    def process(self, x: _Samples | Sequence[_Samples] | npt.ArrayLike) -> _Records: ...
    def gap(self, n: int) -> _Records: ...
    @property
    def drive(self) -> float: ...
    @drive.setter
    def drive(self, v: float) -> None: ...
    @property
    def safe(self) -> bool: ...
    @property
    def dc_leak(self) -> tuple[float, float]: ...
    def clear_latch(self) -> None: ...
    @property
    def tones(self) -> int: ...
    @property
    def setpoint(self) -> float: ...
    @setpoint.setter
    def setpoint(self, r: float) -> None: ...
    @property
    def integral(self) -> float: ...
    @integral.setter
    def integral(self, v: float) -> None: ...
    @property
    def command(self) -> float: ...
    @property
    def last(self) -> np.void: ...
    def windows_for(self, n: int) -> int: ...
    @property
    def samples_seen(self) -> int: ...
    def reset(self) -> None: ...
    def checkpoint(self) -> bytes: ...
    def restore(self, state: bytes | bytearray | memoryview) -> None: ...
    def __getstate__(self) -> bytes: ...
    def __setstate__(self, state: bytes) -> None: ...
    def __getnewargs_ex__(self) -> tuple[tuple[Any, ...], dict[str, Any]]: ...

@final
class PipelineBatch:
    def __new__(cls, pipelines: Sequence[Pipeline], threads: int | None = None) -> Self: ...
    def process(self, x: npt.NDArray[np.int16]) -> _Records: ...
    def set_setpoints(self, r: Sequence[float]) -> None: ...
    def __len__(self) -> int: ...
    @property
    def threads(self) -> int: ...
    def checkpoint(self) -> list[bytes]: ...
    def restore(self, states: Sequence[bytes]) -> None: ...
    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]: ...

# --- measurement chain (crates/selfsense-py/src/chain.rs); the public API is selfsense.chain
_ChainTuple = tuple[float, float, float, float, float, int, float, float]

def validate_chain(c: _ChainTuple) -> None: ...
def chain_response(c: _ChainTuple, f: float | npt.ArrayLike) -> Any: ...
def chain_deembed(c: _ChainTuple, codes: npt.ArrayLike, f: float) -> Any: ...
def adc_quantize(c: _ChainTuple, v: npt.ArrayLike) -> Any: ...
def adc_volts(c: _ChainTuple, codes: npt.ArrayLike) -> Any: ...

# --- multi-tone identification (crates/selfsense-py/src/identify.rs); see selfsense.identify
def fit_status_names() -> list[str]: ...
def identify_impedance(
    f: npt.ArrayLike,
    zt: npt.ArrayLike,
    sigma: npt.ArrayLike | None = None,
    nonnegative: bool = True,
    max_iter: int = 50,
    tol: float = 1e-10,
) -> Any: ...

# --- time-domain simulator (crates/selfsense-py/src/sim.rs); the public API is selfsense.sim
_SimInput = float | npt.NDArray[np.float64] | npt.ArrayLike

@final
class Simulator:
    def __new__(cls, config: dict[str, Any]) -> Self: ...
    def settle(self, command: float, ca: float, rp: float = ...) -> None: ...
    def set_supply_scale(self, scale: float) -> None: ...
    @property
    def sample_index(self) -> int: ...
    @property
    def state(self) -> tuple[float, float, float]: ...
    def process(
        self,
        n: int,
        command: _SimInput,
        ca: _SimInput,
        rp: _SimInput | None = None,
        record: bool = False,
    ) -> tuple[npt.NDArray[np.uint32], dict[str, npt.NDArray[np.float64]] | None]: ...

# --- the core's flag tables and defaults (crates/selfsense-py/src/constants.rs); Python
# builds selfsense.health.Fault, selfsense.PidFlags and the HealthConfig defaults from them
#: ``(name, bit)`` of every bit of the health monitor's fault word, in bit order.
FAULT_BITS: tuple[tuple[str, int], ...]
#: ``(name, bit)`` of every status bit of a PID step, in bit order.
PID_FLAGS: tuple[tuple[str, int], ...]

def health_defaults() -> dict[str, Any]: ...

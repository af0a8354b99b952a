"""The demodulator kernels made for microcontrollers (``"iq_f32"``, ``"iq_q15"``) from
Python: their precision against the ``f64`` kernel on the seed board's codes, the Q15
kernel's exactness (the same bits for any cutting of the stream), and its int16-only
input. Their bit-exactness on an emulated Cortex-M4/M7 is checked by ``scripts/mcu.sh``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from selfsense import PhaseDetector
from selfsense.board import resolve
from selfsense.errors import ParameterError
from selfsense.pipeline import build_pipeline, records
from selfsense.solve import forward_codes

FS, F, N = 40e3, 1e3, 400


def _codes(windows: int = 12, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """int16 (Vnet, Vm) codes of the seed board's network, Ca swept 200 ± 60 pF."""
    b = resolve("seed")
    cas = 200e-12 + 60e-12 * np.sin(np.linspace(0, 3, windows))
    return forward_codes(cas, b.circuit, b.supply, F, FS, N, noise=noise, seed=seed)


def _ca(codes: np.ndarray, algorithm: str) -> np.ndarray:
    b = resolve("seed")
    p = build_pipeline(
        F, FS, N, circuit=b.circuit, supply=b.supply, window="rect", algorithm=algorithm
    )
    return records(p.process(codes))["ca"]


@pytest.mark.parametrize(("algorithm", "bound"), [("iq_f32", 1e-4), ("iq_q15", 1e-6)])
def test_reduced_precision_ca_is_within_its_bound_of_the_f64_kernel(algorithm, bound):
    """Noise-free, the goal is 1e-4 relative; the Q15 table's half-step rounding gives
    about 1e-8 here and the f32 sums about 3e-6 (scripts/mcu.sh measures the same on the
    emulated boards)."""
    codes = _codes()
    ref, got = _ca(codes, "iq"), _ca(codes, algorithm)
    rel = np.max(np.abs(got / ref - 1))
    assert rel < bound
    assert rel > 0  # a reduced precision, not the f64 kernel under another name


def test_q15_error_is_far_below_the_noise_of_a_real_adc():
    """With two codes of ADC noise (the seed board's is about that), the Q15 kernel's
    deviation from f64 is a small fraction of the noise's own spread of Ca."""
    codes = _codes(windows=40, noise=2.0, seed=3)
    ref, q15 = _ca(codes, "iq"), _ca(codes, "iq_q15")
    truth = _ca(_codes(windows=40), "iq")
    noise = np.std(ref / truth - 1)
    assert np.max(np.abs(q15 / ref - 1)) < 0.01 * noise


@settings(max_examples=30, deadline=None)
@given(cuts=st.lists(st.integers(0, 4800), max_size=8), hop=st.sampled_from([400, 150, 37]))
def test_q15_phasors_are_the_same_bits_for_any_cutting_of_the_stream(cuts, hop):
    codes = _codes()
    whole = PhaseDetector(F, FS, N, hop, 2, "iq_q15", "hann").process(codes)
    det = PhaseDetector(F, FS, N, hop, 2, "iq_q15", "hann")
    edges = [0, *sorted(cuts), len(codes)]
    parts = [det.process(codes[a:b]) for a, b in zip(edges, edges[1:], strict=False)]
    np.testing.assert_array_equal(np.concatenate(parts), whole)


@pytest.mark.parametrize("dtype", [np.float64, np.float32, np.int32])
def test_q15_takes_int16_codes_only_and_says_so(dtype):
    det = PhaseDetector(F, FS, N, N, 2, "iq_q15", "rect")
    with pytest.raises(ParameterError, match="int16") as e:
        det.process(_codes().astype(dtype))
    assert e.value.parameter == "x"
    assert det.samples_seen == 0


def test_unknown_algorithm_lists_the_kernels():
    with pytest.raises(ParameterError, match="iq_f32") as e:
        PhaseDetector(F, FS, N, N, 2, "iq_q31", "rect")
    assert e.value.parameter == "algorithm"


def test_forward_codes_read_back_as_their_capacitances():
    """The test vectors' generator: one window per Ca, the tone's phase continuous, int16;
    the f64 pipeline reads each window's Ca back to the codes' rounding (half a code of a
    tone of some 1000 codes, periodic so not averaged away, times the solve's condition:
    2.4e-4 at worst here)."""
    b = resolve("seed")
    cas = np.array([96e-12, 200e-12, 470e-12, 1259e-12])
    codes = forward_codes(cas, b.circuit, b.supply, F, FS, N)
    assert codes.dtype == np.int16 and codes.shape == (4 * N, 2)
    np.testing.assert_allclose(_ca(codes, "iq"), cas, rtol=5e-4)
    noisy = forward_codes(cas, b.circuit, b.supply, F, FS, N, noise=2.0, seed=1)
    assert 1.5 < np.std(noisy.astype(float) - codes) < 2.5

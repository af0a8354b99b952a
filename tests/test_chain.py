"""Measurement-chain description and de-embedding (selfsense.chain)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import signal
from selfsense import Adc, Chain, PhaseDetector, SelfsenseError
from selfsense.reference import chain as ref


def closed_form_response(c: Chain, f):
    return ref.response(f, c.gain, c.attenuation, c.cutoff, c.q)


def test_seed_preset_phase_and_magnitude():
    c = Chain.seed_board()
    # atan((0.1/q) / (1 - 0.01)) = 8.1297 degrees at 1 kHz; exactly 90 at the corner.
    assert -np.angle(c.response(1e3), deg=True) == pytest.approx(
        math.degrees(math.atan2(0.1 * math.sqrt(2), 0.99)), abs=1e-12
    )
    assert -np.angle(c.response(10e3), deg=True) == pytest.approx(90.0, abs=1e-9)
    assert abs(c.response(10e3)) == pytest.approx(0.1 / math.sqrt(2), rel=1e-14)
    assert c.adc.lsb == 2.5 / 4096
    up = Chain.upgrade_1mhz()
    assert up.adc.bits == 16
    # The upgrade keeps the tone/corner ratio: 10 kHz sees what 1 kHz sees on the seed board.
    assert up.response(10e3) == pytest.approx(c.response(1e3), rel=1e-14)


@given(
    f=st.floats(1.0, 1e6),
    gain=st.floats(0.1, 100),
    cutoff=st.floats(1e2, 1e6),
    q=st.floats(0.3, 3.0),
    re=st.floats(-1e4, 1e4),
    im=st.floats(-1e4, 1e4),
)
def test_deembed_matches_closed_form_and_inverts(f, gain, cutoff, q, re, im):
    c = Chain(gain=gain, attenuation=0.1, cutoff=cutoff, q=q, offset=1.25, adc=Adc(12, 0.0, 2.5))
    z = complex(re, im)
    want = z * c.adc.lsb / closed_form_response(c, f)
    got = c.deembed(z, f)
    assert abs(got - want) <= 1e-13 * abs(want) + 1e-300
    assert abs(c.codes_phasor(got, f) - z) <= 1e-12 * abs(z) + 1e-300
    assert c.response(np.array([f, f])).shape == (2,)


@given(
    bits=st.integers(1, 24),
    v=st.floats(-1.0, 4.0),
    lo=st.floats(-1.0, 0.5),
    span=st.floats(0.1, 5.0),
)
def test_adc_matches_reference(bits, v, lo, span):
    c = Chain(
        gain=1.0, attenuation=0.1, cutoff=math.inf, q=0.7, offset=0.0, adc=Adc(bits, lo, lo + span)
    )
    assert c.quantize(v) == ref.quantize(v, bits, lo, lo + span)
    code = ref.quantize(v, bits, lo, lo + span)
    assert c.volts(code) == pytest.approx(
        ref.volts(code, bits, lo, lo + span), rel=1e-15, abs=1e-15
    )
    assert c.response(1e3) == ref.response(1e3, 1.0, 0.1, math.inf, 0.7)


def test_end_to_end_with_a_time_domain_filter():
    """A tone through a continuous-time simulation of the chain (scipy lsim at 400 kHz,
    decimated to 40 kHz, quantised to 12 bits), demodulated and de-embedded, gives back the
    chain-input phasor: amplitude to 0.1 %, phase to 0.05 degrees (quantisation-limited)."""
    c = Chain.seed_board()
    f, fs, up = 1e3, 40e3, 10
    a_in, phi = 0.95, 0.6
    wc = 2 * math.pi * c.cutoff
    lti = signal.lti([c.gain * c.attenuation * wc**2], [1, wc / c.q, wc**2])
    t = np.arange(int(0.06 * fs * up)) / (fs * up)
    _, y, _ = lti.output(a_in * np.cos(2 * math.pi * f * t + phi), t)
    pin = c.offset + y[::up]
    codes = c.quantize(pin)
    start = int(0.01 * fs)  # drop the filter's start-up transient (10 ms)
    det = PhaseDetector(f, fs, 400, channels=1)
    x = det.process(codes[start : start + 2000].astype(np.int16))[:, 0]
    # Reference the phase to t = 0 again: the detector's sample 0 is `start`.
    v = c.deembed(x, f) * np.exp(-2j * math.pi * f * start / fs)
    assert np.all(np.abs(np.abs(v) / a_in - 1) < 1e-3)
    assert np.all(np.abs(np.angle(v) - phi) < math.radians(0.05))
    # Without de-embedding the phase is 8.13 degrees off: the step is not cosmetic.
    raw = x * c.adc.lsb / (c.gain * c.attenuation) * np.exp(-2j * math.pi * f * start / fs)
    assert abs(math.degrees(np.angle(raw[0]) - phi) + 8.13) < 0.05


def test_adc_conversions():
    c = Chain.seed_board()
    assert c.volts(2048) == 1.25
    assert np.array_equal(c.quantize([-1.0, 1.25, 9.0]), [0.0, 2048.0, 4095.0])
    assert c.volts(np.arange(3.0)).tolist() == [0.0, c.adc.lsb, 2 * c.adc.lsb]
    assert c.adc.quantization_sigma == pytest.approx(c.adc.lsb / math.sqrt(12))
    lo, hi = c.pin_range(12.0, 1e3)  # Vnet channel: 12 V through 10:1 stays in 0-2.5 V
    assert 0.0 < lo < hi < 2.5


@pytest.mark.parametrize(
    "field, kw",
    [
        ("gain", dict(gain=0.0)),
        ("attenuation", dict(attenuation=-1.0)),
        ("cutoff", dict(cutoff=float("nan"))),
        ("q", dict(q=0.0)),
        ("offset", dict(offset=float("inf"))),
        ("bits", dict(adc=dict(bits=0))),
        ("v_max", dict(adc=dict(v_max=-1.0))),
    ],
)
def test_validation_names_the_field(field, kw):
    adc = kw.pop("adc", None)
    if adc is not None:  # an Adc is validated when it is made
        with pytest.raises(SelfsenseError, match=field):
            Adc(**{"bits": 12, "v_min": 0.0, "v_max": 2.5, **adc})
        return
    base = dict(gain=1.0, attenuation=0.1, cutoff=10e3, q=0.7, offset=1.25)
    base.update(kw)
    with pytest.raises(SelfsenseError, match=field):
        Chain(**base)
    with pytest.raises(SelfsenseError, match="f"):
        Chain.seed_board().deembed(1.0, -1.0)

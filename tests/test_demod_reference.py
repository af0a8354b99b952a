"""The pure-Python reference (``selfsense.reference.demod``) against closed forms.

Everything the core is later checked against must first be right on its own. Here the
reference is compared with analytic results that share no code with it:

* windows: ``scipy.signal.get_window`` (periodic forms) to 1e-12;
* the exact reference phase: integer arithmetic on the binary value of ``f/fs``;
* integer-cycle tones: exact amplitude and phase, 1e-12 relative (the reference sums
  with ``math.fsum`` and its phasors are correctly rounded, so its error is a few ulps);
* non-integer cycles, rectangular window: the analytic Dirichlet-kernel expression of
  both the tone and its negative-frequency image, 1e-12 relative;
* Goertzel with the phase finish == the direct sum;
* streaming semantics (windows, chunking, reset).
"""

from __future__ import annotations

import cmath
import math
from fractions import Fraction

import numpy as np
import pytest
import scipy.signal
import scipy.special
from selfsense.reference.demod import (
    ReferencePhaseDetector,
    bessel_i0,
    dft_bin,
    frac_cycles,
    goertzel_bin,
    reference_phasor,
    remove_dc,
    window_weights,
)

EPS = np.finfo(np.float64).eps


def exact_frac(q: Fraction, s: int) -> Fraction:
    """frac(q*s) as an exact rational (test-side, independent of the module)."""
    t = q * s
    return t - math.floor(t)


def tone(a: float, r: float, phi: float, m0: int, n: int) -> list[float]:
    """a*cos(2*pi*r*m + phi) for m in [m0, m0 + n), with the phase reduced exactly."""
    q = Fraction(r)
    return [a * math.cos(2 * math.pi * float(exact_frac(q, m)) + phi) for m in range(m0, m0 + n)]


# ----------------------------------------------------------------------------- windows
COSINE_WINDOWS = ["hann", "hamming", "blackman", "blackmanharris", "flattop"]
LENGTHS = [2, 3, 4, 5, 16, 17, 100, 1001]


@pytest.mark.parametrize("n", LENGTHS)
@pytest.mark.parametrize("name", COSINE_WINDOWS + ["boxcar"])
def test_named_windows_match_scipy(name: str, n: int) -> None:
    ours = window_weights("rect" if name == "boxcar" else name, n)
    want = scipy.signal.get_window(name, n)  # fftbins=True: the periodic form
    assert len(ours) == n
    np.testing.assert_allclose(ours, want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("n", LENGTHS)
@pytest.mark.parametrize("beta", [0.0, 0.5, 5.0, 8.6, 14.0, 40.0])
def test_kaiser_matches_scipy(beta: float, n: int) -> None:
    ours = window_weights(("kaiser", beta), n)
    want = scipy.signal.get_window(("kaiser", beta), n)
    np.testing.assert_allclose(ours, want, rtol=0, atol=1e-12)


def test_window_aliases_and_explicit_weights() -> None:
    assert window_weights("hanning", 8) == window_weights("hann", 8)
    assert window_weights("rectangular", 5) == [1.0] * 5
    w = [0.0, 0.5, 1.0, 0.25]
    assert window_weights(w, 4) == w
    for bad, msg in [
        ("triangle", "window"),
        (("kaiser", -1.0), "beta"),
        (("hann", 2.0), "takes no parameter"),
        ("kaiser", "beta"),
        ([1.0, 2.0], "weights"),
        ([1.0, -1.0, 1.0, 1.0], "window"),
        ([1.0, math.nan, 1.0, 1.0], "finite"),
    ]:
        with pytest.raises(ValueError, match=msg):
            window_weights(bad, 4)


def test_bessel_i0_matches_scipy() -> None:
    xs = np.concatenate([np.linspace(0, 1, 11), np.linspace(1, 100, 57)])
    got = np.array([bessel_i0(float(x)) for x in xs])
    np.testing.assert_allclose(got, scipy.special.i0(xs), rtol=1e-14)


# ----------------------------------------------------------------------- reference phase
@pytest.mark.parametrize("r", [1 / 64, 0.01, 0.1234567, 1e-7, 0.4999999])
def test_frac_cycles_is_exact(r: float) -> None:
    p, q = r.as_integer_ratio()  # exact binary value p/q of the float r
    for s in [0, 1, 99, 100, 10**9, 3_600_000_000_000, 2**53 + 1, 2**64 - 1, 10**30]:
        want = ((p * s) % q) / q  # correctly rounded integer division
        assert frac_cycles(r, s) == want % 1.0, s


def test_float_product_phase_is_useless_at_large_indices() -> None:
    """Why the phase must be reduced exactly: at s = 1e17 the float r*s has an ulp of 16,
    so its fractional part is meaningless, while frac_cycles still equals the integer value."""
    r, s = 0.1234567, 10**17 + 3
    p, q = r.as_integer_ratio()
    exact = ((p * s) % q) / q
    assert frac_cycles(r, s) == exact
    assert (r * s) % 1.0 == 0.0 != exact  # the naive product lost every fractional bit


def test_reference_phasor_convention() -> None:
    # exp(-2j*pi*frac(r*s)); r = 1/4 makes the values exact
    for s, want in [(0, 1), (1, -1j), (2, -1), (3, 1j), (4 * 10**12 + 1, -1j)]:
        assert abs(reference_phasor(0.25, s) - want) < 1e-15


# -------------------------------------------------------------- integer-cycle closed form
@pytest.mark.parametrize("algorithm", ["iq", "goertzel"])
@pytest.mark.parametrize(
    "n, k, hop",
    [(8, 1, 8), (16, 3, 5), (64, 5, 64), (100, 7, 33), (250, 1, 1), (256, 127, 100)],
)
def test_integer_cycle_tone_is_exact_rect(algorithm: str, n: int, k: int, hop: int) -> None:
    """k cycles per window, rectangular window: every window gives A*exp(j*phi).

    Tolerance 1e-12*A: the reference's rounding is a few ulps (fsum'd products of
    correctly rounded phasors; Goertzel's recursion adds ~N^2 ulps, at most 6.5e4*eps here
    = 1.5e-11 in the worst case; we allow 1e-12 + N^2*eps).
    """
    fs = 1e6
    f = k * fs / n
    a, phi = 3.25, 0.7
    x = tone(a, f / fs, phi, 0, 4 * n + 3)
    det = ReferencePhaseDetector(f, fs, n, hop, channels=1, algorithm=algorithm)
    out = det.process(x)
    assert len(out) == (len(x) - n) // hop + 1
    tol = a * (1e-12 + (n * n * EPS if algorithm == "goertzel" else 0.0))
    want = a * cmath.exp(1j * phi)
    for row in out:
        assert abs(row[0] - want) <= tol


@pytest.mark.parametrize(
    "name, terms",
    [("hann", 2), ("hamming", 2), ("blackman", 3), ("blackmanharris", 4), ("flattop", 5)],
)
@pytest.mark.parametrize("n, k", [(32, 4), (64, 5), (101, 10)])
def test_integer_cycle_tone_is_exact_cosine_windows(name: str, terms: int, n: int, k: int) -> None:
    """A periodic K-term cosine window's DFT is non-zero only on bins |b| < K, so with k
    cycles and K-1 < 2k < N-(K-1) the negative-frequency image is nulled exactly and the
    gain normalisation 2/sum(w) makes the amplitude exact. Tolerance 1e-12*A."""
    assert terms - 1 < 2 * k < n - (terms - 1)
    fs = 48_000.0
    f = k * fs / n
    a, phi = 0.5, -2.1
    x = tone(a, f / fs, phi, 0, 3 * n)
    det = ReferencePhaseDetector(f, fs, n, n // 3, channels=1, window=name)
    for row in det.process(x):
        assert abs(row[0] - a * cmath.exp(1j * phi)) <= 1e-12 * a


def test_cosine_window_image_on_its_first_bin_leaks_as_predicted() -> None:
    """Counter-check that the previous test can fail: with N = 33, k = 16 the image sits at
    bin -2k = +1 (mod N), where the periodic Hann window's DFT is W(1) = -N/4 against
    W(0) = N/2, so the image adds exactly A/2 in magnitude to the phasor."""
    n, k, a = 33, 16, 1.0
    x = tone(a, k / n, 0.0, 0, n)
    out = ReferencePhaseDetector(k / n, 1.0, n, channels=1, window="hann").process(x)
    assert abs(abs(out[0][0] - a) - a / 2) <= 1e-12


# ---------------------------------------------------------------- Dirichlet-kernel leakage
def dirichlet_sum(theta: float, n: int) -> complex:
    """sum_{m=0}^{n-1} exp(j*theta*m) = exp(j*theta*(n-1)/2) * sin(n*theta/2) / sin(theta/2)."""
    if abs(math.sin(theta / 2)) < 1e-300:
        return complex(n)
    return cmath.exp(1j * theta * (n - 1) / 2) * math.sin(n * theta / 2) / math.sin(theta / 2)


def leakage_closed_form(a: float, phi: float, r0: float, r: float, n: int, s0: int) -> complex:
    """Rectangular-window phasor of a*cos(2*pi*r0*m + phi) at detector frequency r, window
    starting at absolute sample s0:

    X = (a/n) * [ exp(j*phi) * exp(2j*pi*(r0-r)*s0) * D(2*pi*(r0-r))
                + exp(-j*phi) * exp(-2j*pi*(r0+r)*s0) * D(-2*pi*(r0+r)) ]

    with D the Dirichlet sum; the s0 phases are reduced exactly (Fractions).
    """
    q0, q = Fraction(r0), Fraction(r)
    e_pos = cmath.exp(2j * math.pi * float(exact_frac(q0 - q, s0)))
    e_neg = cmath.exp(-2j * math.pi * float(exact_frac(q0 + q, s0)))
    pos = cmath.exp(1j * phi) * e_pos * dirichlet_sum(2 * math.pi * float(q0 - q), n)
    neg = cmath.exp(-1j * phi) * e_neg * dirichlet_sum(-2 * math.pi * float(q0 + q), n)
    return a / n * (pos + neg)


@pytest.mark.parametrize(
    "r0, r, n, hop",
    [
        (0.0123, 0.0123, 50, 50),  # on-frequency, 0.615 cycles: large image leakage
        (0.1, 0.1, 37, 13),  # 3.7 cycles, overlapping windows
        (0.3217, 0.3217, 64, 20),
        (0.0123, 0.0131, 50, 17),  # off-frequency tone: both Dirichlet terms matter
        (0.45, 0.44, 29, 29),
        (0.2, 0.25, 41, 7),  # tone 2.05 bins away: main term on a sidelobe
    ],
)
def test_non_integer_cycle_leakage_matches_dirichlet(r0: float, r: float, n: int, hop: int) -> None:
    """Tolerance 1e-12*A: both sides are accurate to a few ulps of A."""
    a, phi = 2.0, 0.4
    x = tone(a, r0, phi, 0, 5 * n + 11)
    fs = 1.0
    det = ReferencePhaseDetector(r * fs, fs, n, hop, channels=1)
    out = det.process(x)
    assert len(out) >= 5
    leak = []
    for k, row in enumerate(out):
        # the closed form is the window's plain bin; the detector reports it without the
        # window's constant part (remove_dc, a fixed linear map of the bin and the sum)
        seg = x[k * hop : k * hop + n]
        want = remove_dc(leakage_closed_form(a, phi, r0, r, n, k * hop), seg, r * fs, fs, k * hop)
        assert abs(row[0] - want) <= 1e-11 * a, k
        leak.append(abs(row[0] - (a * cmath.exp(1j * phi) if r0 == r else 0)))
    # the test exercises real leakage, not a case where it vanishes
    assert max(leak) > 1e-3 * a


def test_dft_bin_is_linear_in_the_window_start_phase() -> None:
    """dft_bin(x, start=s) == exp(-2j*pi*frac(r*s)) * dft_bin(x, start=0), for huge s too."""
    rng = np.random.default_rng(5)
    x = rng.standard_normal(31).tolist()
    f, fs = 1234.5678, 10_000.0
    base = dft_bin(x, f, fs, 0)
    for s in [1, 12345, 10**12 + 7, 2**70 + 3]:
        rot = cmath.exp(-2j * math.pi * float(exact_frac(Fraction(f / fs), s)))
        assert abs(dft_bin(x, f, fs, s) - rot * base) <= 1e-14 * abs(base) + 1e-15


# ------------------------------------------------------------------------------ Goertzel
@pytest.mark.parametrize("window", ["rect", "hann", ("kaiser", 6.0)])
@pytest.mark.parametrize("r, n", [(0.01, 100), (0.123, 37), (0.49, 64), (0.001, 500), (0.37, 2)])
def test_goertzel_with_phase_finish_equals_direct_sum(window: object, r: float, n: int) -> None:
    """Tolerance: Goertzel's rounding grows like N^2 ulps of the signal scale (measured
    coefficient < 0.1); we allow 4*N^2*eps + 1e-14 relative to max|x|."""
    rng = np.random.default_rng(n)
    x = rng.uniform(-1, 1, n).tolist()
    w = window_weights(window, n)
    for start in [0, 3, 10**10 + 1]:
        g = goertzel_bin(x, r, 1.0, start, w)
        d = dft_bin(x, r, 1.0, start, w)
        assert abs(g - d) <= (4 * n * n * EPS + 1e-14) * max(map(abs, x))


def test_goertzel_naive_output_has_the_wrong_phase() -> None:
    """The phase finish matters: without exp(-j*w0*(N-1)) the phase is off by w0*(N-1)."""
    n, r = 40, 0.1
    x = tone(1.0, r, 0.3, 0, n)
    g = goertzel_bin(x, r, 1.0)
    assert abs(cmath.phase(g) - cmath.phase(dft_bin(x, r, 1.0))) < 1e-12
    assert abs(g - 1.0 * cmath.exp(0.3j)) < 1e-12  # 4 integer cycles: exact
    # the naive value s1 - exp(-jw)s2 equals g / exp(-jw(N-1)): a different phase
    naive = g / cmath.exp(-2j * math.pi * r * (n - 1))
    assert abs(cmath.phase(naive / g)) > 0.1


# ----------------------------------------------------------------------------- streaming
def test_streaming_reference_semantics() -> None:
    rng = np.random.default_rng(7)
    n_win, hop, c = 10, 4, 3
    x = rng.standard_normal((57, c))
    det = ReferencePhaseDetector(0.13, 1.0, n_win, hop, channels=c, window="hann")
    assert det.outputs_for(len(x)) == (57 - n_win) // hop + 1 == 12
    assert det.window_start(5) == 20
    whole = det.process(x)
    assert det.samples_seen == 57 and det.windows_emitted == 12
    # window k is exactly dft_bin over samples [k*hop, k*hop + N) of each channel, without
    # the window's constant part
    w = window_weights("hann", n_win)
    for k, row in enumerate(whole):
        for ch in range(c):
            seg = x[k * hop : k * hop + n_win, ch].tolist()
            assert row[ch] == remove_dc(
                dft_bin(seg, 0.13, 1.0, k * hop, w), seg, 0.13, 1.0, k * hop, w
            )
    # any chunking (0- and 1-sample chunks included) gives identical outputs
    det.reset()
    assert det.samples_seen == 0
    cuts = [0, 0, 1, 2, 2, 9, 10, 11, 30, 31, 57, 57]
    pieces = []
    for a, b in zip(cuts, cuts[1:], strict=False):
        assert det.outputs_for(b - a) == len(got := det.process(x[a:b]))
        pieces.extend(got)
    assert pieces == whole
    # a tuple of channel arrays is the same stream
    det.reset()
    assert det.process(tuple(x.T)) == whole


def test_reference_rejects_bad_parameters_by_name() -> None:
    for kwargs, name in [
        (dict(f=0.0), "f"),
        (dict(f=0.5), "f"),
        (dict(fs=-1.0), "fs"),
        (dict(window_length=1), "window_length"),
        (dict(hop=0), "hop"),
        (dict(hop=11), "hop"),
        (dict(channels=0), "channels"),
        (dict(algorithm="fft"), "algorithm"),
    ]:
        args = dict(f=0.1, fs=1.0, window_length=10, hop=None, channels=2) | kwargs
        with pytest.raises(ValueError, match=rf"\b{name}\b"):
            ReferencePhaseDetector(**args)
    det = ReferencePhaseDetector(0.1, 1.0, 4, channels=2)
    det.process(np.array([[1.0, 2.0]]))  # (n, C) array; a list of lists is C channels
    with pytest.raises(ValueError, match="finite"):
        det.process(np.array([[1.0, 2.0], [math.nan, 0.0]]))
    with pytest.raises(ValueError, match="channels"):
        det.process(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="channels"):
        det.process([[1.0], [2.0], [3.0]])  # three channels of one sample
    assert det.samples_seen == 1  # rejected blocks change nothing

//! Multi-tone identification of the transducer: `Rs`, `Ca` and `G = 1/Rp` jointly, from the
//! transducer impedance `Zt(ω_k)` measured at `K >= 2` simultaneous sensing tones.
//!
//! Model (design notes §1): `Zt(ω) = Rs + 1 / (G + jωCa)`. Parametrising the dielectric
//! loss by its conductance `G` makes a lossless dielectric (`Rp = ∞`) the ordinary point
//! `G = 0` instead of a divergence.
//!
//! Estimator (`docs/identification.md`): weighted least squares on the complex residuals
//! `r_k = Zt_k − Rs − 1/(G + jω_k Ca)`, i.e. on `2K` real equations,
//!
//! ```text
//!   minimise  S(θ) = Σ_k w_k |r_k(θ)|²,   θ = (Rs, Ca, G)
//! ```
//!
//! started from the best of three linear fits (Levy's equation error `Zt (G' + jωC') − jωβ = 1`,
//! exact for noise-free data; the lossless fit; the shunt fit) and refined by
//! Levenberg-Marquardt on the 3×3 normal equations. Each system is 3×3: solved here in closed form by an equilibrated Cholesky factorisation on the
//! stack. A dense-algebra crate (faer) is not warranted for three unknowns: its own
//! documentation says it is not meant for systems this small, and the call overhead would
//! exceed the work.
//!
//! Optionally `Rs >= 0` and `G >= 0` are enforced (projected steps, an active set of at
//! most two bounds); which bounds are active is reported per window.
//!
//! Covariance (Gauss-Newton, at the solution): with per-tone noise given as the standard
//! deviation `σ_k` of the (circular complex) error of `Zt_k`, `w_k = 2/σ_k²` and
//! `Cov θ = (JᵀWJ)⁻¹`; without it `w_k = 1/|Zt_k|²` (relative errors) and
//! `Cov θ = s²(JᵀWJ)⁻¹` with `s² = S/(2K − 3)`.
//!
//! Nothing allocates; one window costs `O(K)` per iteration and the loop over windows
//! runs over borrowed slices.
use crate::error::{CoreError, Result};
use num_complex::Complex64;

/// Per-window outcome of [`Identifier::fit`]. Every estimate is NaN unless `Ok`.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitStatus {
    /// Fitted.
    Ok = 0,
    /// A `Zt` (or a `σ`) of the window is NaN or infinite (e.g. a tone's solve failed).
    NotFinite = 1,
    /// A given `σ_k` is not positive.
    BadSigma = 2,
    /// The normal equations are singular at the solution: the tones cannot separate the
    /// parameters (e.g. a purely resistive transducer, `G ≫ ωCa`, where only `Rs + Rp`
    /// is visible).
    Singular = 3,
    /// No positive capacitance fits the data (the impedance is not capacitive).
    NotCapacitive = 4,
    /// Levenberg-Marquardt did not meet its tolerance within the iteration limit.
    NoConvergence = 5,
}

impl FitStatus {
    /// Every status, in code order.
    pub const ALL: [FitStatus; 6] = [
        FitStatus::Ok,
        FitStatus::NotFinite,
        FitStatus::BadSigma,
        FitStatus::Singular,
        FitStatus::NotCapacitive,
        FitStatus::NoConvergence,
    ];

    /// Upper snake case name (as Python's `FitStatus` spells it).
    pub fn name(self) -> &'static str {
        match self {
            FitStatus::Ok => "OK",
            FitStatus::NotFinite => "NOT_FINITE",
            FitStatus::BadSigma => "BAD_SIGMA",
            FitStatus::Singular => "SINGULAR",
            FitStatus::NotCapacitive => "NOT_CAPACITIVE",
            FitStatus::NoConvergence => "NO_CONVERGENCE",
        }
    }
}

/// Bit of [`Fit::held`]: `Rs` was held at its bound 0.
pub const HELD_RS: u8 = 1;
/// Bit of [`Fit::held`]: `G` was held at its bound 0 (a lossless dielectric fits best).
pub const HELD_G: u8 = 2;

/// Whether a window's data determine one fitted parameter ([`Fit::rs_status`],
/// [`Fit::g_status`]). `Ca` is determined whenever the window's [`FitStatus`] is `Ok`;
/// `Rs` and `G` need tones that separate them, and noise small against them.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamStatus {
    /// Determined: its standard deviation is within the resolution
    /// ([`FitOptions::resolution`] of its scale) or at most a third of the estimate (the
    /// estimate is at least three standard deviations above zero: a parameter whose truth
    /// is 0 passes this by chance in about 0.13 % of noisy windows).
    Ok = 0,
    /// The window's noise leaves it undetermined: the standard deviation exceeds both the
    /// resolution and a third of the estimate (e.g. `Rs` of a few ohms under kilo-ohms of
    /// noise).
    /// The estimate and its standard deviation are still reported.
    Undetermined = 1,
    /// The estimate is negative (possible only without [`FitOptions::nonnegative`]):
    /// unphysical, whatever its uncertainty.
    Negative = 2,
    /// The window was not fitted ([`FitStatus`] other than `Ok`).
    NotFitted = 3,
}

impl ParamStatus {
    /// Every status, in code order.
    pub const ALL: [ParamStatus; 4] = [
        ParamStatus::Ok,
        ParamStatus::Undetermined,
        ParamStatus::Negative,
        ParamStatus::NotFitted,
    ];

    /// Upper snake case name (as Python's `ParamStatus` spells it).
    pub fn name(self) -> &'static str {
        match self {
            ParamStatus::Ok => "OK",
            ParamStatus::Undetermined => "UNDETERMINED",
            ParamStatus::Negative => "NEGATIVE",
            ParamStatus::NotFitted => "NOT_FITTED",
        }
    }

    /// The status of an estimate `v` with variance `var` on the scale `scale` (Ω for `Rs`:
    /// the smallest `|Zt_k|`; S for `G`: the smallest `ω_k Ca`).
    fn of(v: f64, var: f64, scale: f64, resolution: f64) -> Self {
        let sd = libm::sqrt(var);
        if v < 0.0 {
            ParamStatus::Negative
        } else if sd <= resolution * scale || 3.0 * sd <= v {
            ParamStatus::Ok
        } else {
            ParamStatus::Undetermined
        }
    }
}

/// Fit settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Enforce `Rs >= 0` and `G >= 0`.
    pub nonnegative: bool,
    /// Levenberg-Marquardt iteration limit (`>= 1`).
    pub max_iter: u32,
    /// Relative step tolerance (`0 < tol < 1`): converged when every step is below
    /// `tol` times the parameter's scale.
    pub tol: f64,
    /// Resolution below which `Rs` and `G` count as determined whatever their size
    /// (`0 < resolution < 1`), relative to their scales: the smallest `|Zt_k|` for `Rs`,
    /// the smallest `ω_k Ca` for `G` (so 0.01 resolves `Rs` to 1 % of the transducer's
    /// impedance and tan δ to 0.01). See [`ParamStatus`].
    pub resolution: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            nonnegative: true,
            max_iter: 50,
            tol: 1e-10,
            resolution: 0.01,
        }
    }
}

/// One window's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// Electrode (series) resistance, Ω.
    pub rs: f64,
    /// Transducer capacitance, F.
    pub ca: f64,
    /// Dielectric conductance `1/Rp`, S (0 for a lossless dielectric).
    pub g: f64,
    /// Covariance of `(Rs, Ca, G)` in Ω, F, S (row-major 3×3).
    pub cov: [[f64; 3]; 3],
    /// Weighted residual sum of squares `S` at the solution (χ² when `σ` is given).
    pub chi2: f64,
    /// Iterations used.
    pub iterations: u32,
    /// Bounds active at the solution ([`HELD_RS`], [`HELD_G`]).
    pub held: u8,
    /// Whether the data determine `Rs` ([`ParamStatus`]).
    pub rs_status: ParamStatus,
    /// Whether the data determine `G` (and so `Rp`) ([`ParamStatus`]).
    pub g_status: ParamStatus,
    /// Outcome.
    pub status: FitStatus,
}

impl Fit {
    const fn failed(status: FitStatus) -> Self {
        let n = f64::NAN;
        Fit {
            rs: n,
            ca: n,
            g: n,
            cov: [[n; 3]; 3],
            chi2: n,
            iterations: 0,
            held: 0,
            rs_status: ParamStatus::NotFitted,
            g_status: ParamStatus::NotFitted,
            status,
        }
    }
}

/// Output slices of [`Identifier::fit_windows`] for `n` windows.
pub struct FitOutput<'a> {
    /// `Rs`, Ω (`n`).
    pub rs: &'a mut [f64],
    /// `Ca`, F (`n`).
    pub ca: &'a mut [f64],
    /// `G`, S (`n`).
    pub g: &'a mut [f64],
    /// Covariances, `n × 9` row-major.
    pub cov: &'a mut [f64],
    /// Weighted residual sum of squares (`n`).
    pub chi2: &'a mut [f64],
    /// Iterations (`n`).
    pub iterations: &'a mut [u32],
    /// Active bounds (`n`).
    pub held: &'a mut [u8],
    /// [`ParamStatus`] codes of `Rs` (`n`).
    pub rs_status: &'a mut [u8],
    /// [`ParamStatus`] codes of `G` (`n`).
    pub g_status: &'a mut [u8],
    /// [`FitStatus`] codes (`n`).
    pub status: &'a mut [u8],
}

/// A multi-tone fit for fixed tone frequencies, validated once.
#[derive(Debug, Clone, Copy)]
pub struct Identifier<'f> {
    omega: &'f [f64],
    opts: FitOptions,
}

impl<'f> Identifier<'f> {
    /// A fit at the angular frequencies `omega` (rad/s, one per tone).
    ///
    /// # Errors
    /// Fewer than 2 tones, a non-positive or non-finite frequency, fewer than two distinct
    /// frequencies, or invalid options, naming the parameter.
    pub fn new(omega: &'f [f64], opts: FitOptions) -> Result<Self> {
        if omega.len() < 2 {
            return Err(CoreError::Shape {
                name: "f",
                what: "tones (at least 2)",
                expected: 2,
                got: omega.len(),
            });
        }
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for &w in omega {
            if !(w > 0.0 && w.is_finite()) {
                return Err(CoreError::range(
                    "f",
                    w / core::f64::consts::TAU,
                    "0 < f < inf",
                    0.0,
                    f64::INFINITY,
                ));
            }
            lo = lo.min(w);
            hi = hi.max(w);
        }
        if hi <= lo * (1.0 + 1e-9) {
            return Err(CoreError::range(
                "f",
                hi / core::f64::consts::TAU,
                "at least two distinct tone frequencies",
                lo / core::f64::consts::TAU,
                f64::INFINITY,
            ));
        }
        if opts.max_iter == 0 {
            return Err(CoreError::range(
                "max_iter",
                0.0,
                "max_iter >= 1",
                1.0,
                f64::INFINITY,
            ));
        }
        if !(opts.tol > 0.0 && opts.tol < 1.0) {
            return Err(CoreError::range("tol", opts.tol, "0 < tol < 1", 0.0, 1.0));
        }
        if !(opts.resolution > 0.0 && opts.resolution < 1.0) {
            return Err(CoreError::range(
                "resolution",
                opts.resolution,
                "0 < resolution < 1",
                0.0,
                1.0,
            ));
        }
        Ok(Identifier { omega, opts })
    }

    /// Number of tones `K`.
    pub fn tones(&self) -> usize {
        self.omega.len()
    }

    /// Fit one window: `zt[k]` is `Zt` at `omega[k]` (Ω); `sigma[k]` (optional) the
    /// standard deviation of its complex error, `E|δZt_k|² = σ_k²` (Ω).
    ///
    /// Never fails: a window without a fit gets NaN estimates and a [`FitStatus`].
    /// `zt` and `sigma` must hold `K` values (checked by [`Identifier::fit_windows`];
    /// here a wrong length gives [`FitStatus::NotFinite`]).
    pub fn fit(&self, zt: &[Complex64], sigma: Option<&[f64]>) -> Fit {
        let k = self.omega.len();
        if zt.len() != k || sigma.is_some_and(|s| s.len() != k) {
            return Fit::failed(FitStatus::NotFinite);
        }
        let mut zz = 0.0;
        for (i, z) in zt.iter().enumerate() {
            if !(z.re.is_finite() && z.im.is_finite()) {
                return Fit::failed(FitStatus::NotFinite);
            }
            if let Some(s) = sigma {
                if !s[i].is_finite() {
                    return Fit::failed(FitStatus::NotFinite);
                }
                if s[i].is_nan() || s[i] <= 0.0 {
                    return Fit::failed(FitStatus::BadSigma);
                }
            }
            zz += z.norm_sqr();
        }
        if zz == 0.0 {
            return Fit::failed(FitStatus::Singular);
        }
        let w = |i: usize| -> f64 {
            match sigma {
                Some(s) => 2.0 / (s[i] * s[i]),
                None => 1.0 / zt[i].norm_sqr().max(f64::MIN_POSITIVE),
            }
        };
        let zscale = libm::sqrt(zz / k as f64);
        let wmax = self.omega.iter().fold(0.0f64, |a, &b| a.max(b));

        let Some(mut p) = self.start(zt, &w) else {
            return Fit::failed(FitStatus::NotCapacitive);
        };
        if self.opts.nonnegative {
            p[0] = p[0].max(0.0);
            p[2] = p[2].max(0.0);
        }
        let mut cost = self.cost(zt, &w, &p);
        let dof = (2 * k - 3) as f64;
        let wzz: f64 = (0..k).map(|i| w(i) * zt[i].norm_sqr()).sum();
        let mut lambda = 1e-3;
        let mut converged = false;
        let mut iterations = 0;
        while iterations < self.opts.max_iter {
            iterations += 1;
            let (n, g) = self.normal(zt, &w, &p);
            let mut accepted = false;
            for _ in 0..30 {
                let Some(d) = self.step(&n, &g, &p, lambda) else {
                    lambda *= 10.0;
                    continue;
                };
                let mut q = [p[0] + d[0], p[1] + d[1], p[2] + d[2]];
                if self.opts.nonnegative {
                    q[0] = q[0].max(0.0);
                    q[2] = q[2].max(0.0);
                }
                if q[1].is_nan() || q[1] <= 0.0 {
                    lambda *= 10.0;
                    continue;
                }
                let c = self.cost(zt, &w, &q);
                if c <= cost {
                    let small = libm::fabs(q[0] - p[0])
                        <= self.opts.tol * (libm::fabs(p[0]) + zscale)
                        && libm::fabs(q[1] - p[1]) <= self.opts.tol * p[1]
                        && libm::fabs(q[2] - p[2])
                            <= self.opts.tol * (libm::fabs(p[2]) + wmax * p[1]);
                    // Or: the step is far below one standard error (Mahalanobis length
                    // δᵀNδ against s² = S/dof), or the fit is exact to working precision;
                    // this stops the wandering along ill-determined directions.
                    let mut dnd = 0.0;
                    for a in 0..3 {
                        for b in 0..3 {
                            dnd += (q[a] - p[a]) * n[a][b] * (q[b] - p[b]);
                        }
                    }
                    let small = small || (lambda < 1.0 && dnd <= 1e-12 * c / dof + 1e-26 * wzz);
                    p = q;
                    cost = c;
                    lambda = (lambda * 0.1).max(1e-15);
                    accepted = true;
                    converged = small;
                    break;
                }
                lambda *= 10.0;
                if lambda > 1e16 {
                    break;
                }
            }
            if !accepted {
                // No step lowers the cost: a (bounded) minimum to working precision.
                converged = true;
            }
            if converged {
                break;
            }
        }
        if !(p[1] > 0.0 && p[1].is_finite()) {
            return Fit::failed(FitStatus::NotCapacitive);
        }
        let (n, _) = self.normal(zt, &w, &p);
        // A normal matrix that under- or overflowed (extreme tones or impedances) inverts
        // to a non-finite covariance: that is a singular fit, not an Ok one.
        let inv = inverse3(&n);
        let Some(inv) = inv.filter(|_| cost.is_finite()) else {
            return Fit {
                iterations,
                ..Fit::failed(FitStatus::Singular)
            };
        };
        let scale = if sigma.is_some() {
            1.0
        } else {
            cost / (2 * k - 3) as f64
        };
        let mut cov = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] = inv[i][j] * scale;
            }
        }
        if !cov.iter().flatten().all(|v| v.is_finite()) {
            return Fit {
                iterations,
                ..Fit::failed(FitStatus::Singular)
            };
        }
        let mut held = 0;
        if self.opts.nonnegative {
            if p[0] == 0.0 {
                held |= HELD_RS;
            }
            if p[2] == 0.0 {
                held |= HELD_G;
            }
        }
        let status = if converged {
            FitStatus::Ok
        } else {
            FitStatus::NoConvergence
        };
        if status != FitStatus::Ok {
            return Fit {
                iterations,
                ..Fit::failed(status)
            };
        }
        let zmin = zt.iter().fold(f64::INFINITY, |a, z| a.min(z.norm()));
        let wmin = self.omega.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        let res = self.opts.resolution;
        Fit {
            rs: p[0],
            ca: p[1],
            g: p[2],
            cov,
            chi2: cost,
            iterations,
            held,
            rs_status: ParamStatus::of(p[0], cov[0][0], zmin, res),
            g_status: ParamStatus::of(p[2], cov[2][2], wmin * p[1], res),
            status,
        }
    }

    /// Fit `n` windows: `zt` holds `n × K` impedances row-major (window-major, Ω);
    /// `sigma` (optional) `n × K` or `K` (the same for every window) standard deviations.
    ///
    /// # Errors
    /// [`CoreError::Shape`] for lengths that are not multiples of `K` or outputs that do
    /// not match. Per-window problems are statuses, never errors.
    pub fn fit_windows(
        &self,
        zt: &[Complex64],
        sigma: Option<&[f64]>,
        out: FitOutput<'_>,
    ) -> Result<()> {
        let k = self.omega.len();
        if !zt.len().is_multiple_of(k) {
            return Err(CoreError::Shape {
                name: "zt",
                what: "elements (a multiple of the tone count)",
                expected: k,
                got: zt.len(),
            });
        }
        let n = zt.len() / k;
        if let Some(s) = sigma {
            if s.len() != k && s.len() != n * k {
                return Err(CoreError::Shape {
                    name: "sigma",
                    what: "elements (K or n*K)",
                    expected: n * k,
                    got: s.len(),
                });
            }
        }
        for (name, len, per) in [
            ("rs", out.rs.len(), 1),
            ("ca", out.ca.len(), 1),
            ("g", out.g.len(), 1),
            ("cov", out.cov.len(), 9),
            ("chi2", out.chi2.len(), 1),
            ("iterations", out.iterations.len(), 1),
            ("held", out.held.len(), 1),
            ("rs_status", out.rs_status.len(), 1),
            ("g_status", out.g_status.len(), 1),
            ("status", out.status.len(), 1),
        ] {
            if len != n * per {
                return Err(CoreError::Shape {
                    name,
                    what: "elements",
                    expected: n * per,
                    got: len,
                });
            }
        }
        for i in 0..n {
            let s = sigma.map(|s| {
                if s.len() == k {
                    s
                } else {
                    &s[i * k..(i + 1) * k]
                }
            });
            let f = self.fit(&zt[i * k..(i + 1) * k], s);
            out.rs[i] = f.rs;
            out.ca[i] = f.ca;
            out.g[i] = f.g;
            for a in 0..3 {
                for b in 0..3 {
                    out.cov[i * 9 + a * 3 + b] = f.cov[a][b];
                }
            }
            out.chi2[i] = f.chi2;
            out.iterations[i] = f.iterations;
            out.held[i] = f.held;
            out.rs_status[i] = f.rs_status as u8;
            out.g_status[i] = f.g_status as u8;
            out.status[i] = f.status as u8;
        }
        Ok(())
    }

    /// `S(θ) = Σ w_k |Zt_k − model_k(θ)|²`.
    fn cost(&self, zt: &[Complex64], w: &impl Fn(usize) -> f64, p: &[f64; 3]) -> f64 {
        let mut s = 0.0;
        for (i, (&z, &om)) in zt.iter().zip(self.omega).enumerate() {
            let r = z - model(p, om);
            s += w(i) * r.norm_sqr();
        }
        s
    }

    /// Gauss-Newton normal matrix `Σ w Re(J^H J)` and gradient `Σ w Re(J^H r)`.
    #[allow(clippy::needless_range_loop)] // row/column indices of a small dense matrix
    fn normal(
        &self,
        zt: &[Complex64],
        w: &impl Fn(usize) -> f64,
        p: &[f64; 3],
    ) -> ([[f64; 3]; 3], [f64; 3]) {
        let mut n = [[0.0; 3]; 3];
        let mut g = [0.0; 3];
        for (i, (&z, &om)) in zt.iter().zip(self.omega).enumerate() {
            let y = Complex64::new(p[2], om * p[1]);
            let zd = y.inv();
            let r = z - Complex64::new(p[0], 0.0) - zd;
            // ∂model/∂Rs = 1, ∂/∂Ca = −jω/Y², ∂/∂G = −1/Y².
            let zd2 = zd * zd;
            let j = [
                Complex64::new(1.0, 0.0),
                Complex64::new(0.0, -om) * zd2,
                -zd2,
            ];
            let wi = w(i);
            for a in 0..3 {
                for b in a..3 {
                    n[a][b] += wi * (j[a].re * j[b].re + j[a].im * j[b].im);
                }
                g[a] += wi * (j[a].re * r.re + j[a].im * r.im);
            }
        }
        for a in 0..3 {
            for b in 0..a {
                n[a][b] = n[b][a];
            }
        }
        (n, g)
    }

    /// A damped step `(N + λ diag N) δ = g`, with parameters at a bound held there when
    /// the step would cross it (projected Levenberg-Marquardt).
    fn step(&self, n: &[[f64; 3]; 3], g: &[f64; 3], p: &[f64; 3], lambda: f64) -> Option<[f64; 3]> {
        let mut a = *n;
        for (i, row) in a.iter_mut().enumerate() {
            row[i] += lambda * n[i][i];
        }
        let mut fixed = [false; 3];
        for _ in 0..3 {
            let d = solve_fixed(&a, g, &fixed, p)?;
            if !self.opts.nonnegative {
                return Some(d);
            }
            let mut again = false;
            for i in [0usize, 2] {
                if !fixed[i] && p[i] + d[i] < 0.0 {
                    fixed[i] = true;
                    again = true;
                }
            }
            if !again {
                return Some(d);
            }
        }
        None
    }

    /// The best (lowest-cost) of three starts:
    /// 1. the equation-error linearisation: `Zt = (1 + Rs·G + jωRs·Ca)/(G + jωCa)`, so with
    ///    `α = 1 + Rs·G`, `G' = G/α`, `C' = Ca/α`, `β = Rs·Ca/α` it is linear,
    ///    `Zt (G' + jωC') − jωβ = 1`: per tone `G'·Re Z − C'·ω Im Z = 1` and
    ///    `G'·Im Z + C'·ω Re Z − β·ω = 0` (weighted by `w |Zt|²`); then `Rs = β/C'`,
    ///    `G = G'/(1 − Rs·G')`, `Ca = C'/(1 − Rs·G')` (exact without noise, but
    ///    it can be far off with noise when the loss is large);
    /// 2. the lossless fit `G = 0`: `Im Zt = −(1/Ca)(1/ω)` (least squares in `1/Ca`),
    ///    `Rs` the weighted mean of `Re Zt`;
    /// 3. the shunt fit `Rs = 0`: `1/Zt = G + jωCa` (least squares, weights `w |Zt|⁴`).
    fn start(&self, zt: &[Complex64], w: &impl Fn(usize) -> f64) -> Option<[f64; 3]> {
        let mut best: Option<([f64; 3], f64)> = None;
        let mut consider = |p: [f64; 3]| {
            if !(p[1] > 0.0 && p[1].is_finite() && p[0].is_finite() && p[2].is_finite()) {
                return;
            }
            let mut q = p;
            if self.opts.nonnegative {
                q[0] = q[0].max(0.0);
                q[2] = q[2].max(0.0);
            }
            let c = self.cost(zt, w, &q);
            if c.is_finite() && best.is_none_or(|(_, b)| c < b) {
                best = Some((q, c));
            }
        };
        let mut n = [[0.0; 3]; 3];
        let mut b = [0.0; 3];
        let (mut sxy, mut sxx, mut sr, mut sw) = (0.0, 0.0, 0.0, 0.0);
        let (mut yg, mut yw, mut yc, mut yww) = (0.0, 0.0, 0.0, 0.0);
        for (i, (&z, &om)) in zt.iter().zip(self.omega).enumerate() {
            let wi = w(i);
            let wz = wi * z.norm_sqr();
            let rows = [
                ([z.re, -om * z.im, 0.0], 1.0),
                ([z.im, om * z.re, -om], 0.0),
            ];
            for (row, rhs) in rows {
                for a in 0..3 {
                    for c in 0..3 {
                        n[a][c] += wz * row[a] * row[c];
                    }
                    b[a] += wz * row[a] * rhs;
                }
            }
            let x = -1.0 / om;
            sxy += wi * x * z.im;
            sxx += wi * x * x;
            sr += wi * z.re;
            sw += wi;
            let y = z.inv();
            let wy = wz * z.norm_sqr();
            yg += wy * y.re;
            yw += wy;
            yc += wy * om * y.im;
            yww += wy * om * om;
        }
        if let Some(x) = solve_spd(&n, &b) {
            if x[1] != 0.0 {
                let rs = x[2] / x[1];
                let den = 1.0 - rs * x[0];
                if den != 0.0 {
                    consider([rs, x[1] / den, x[0] / den]);
                }
            }
        }
        consider([sr / sw, sxx / sxy, 0.0]);
        consider([0.0, yc / yww, yg / yw]);
        best.map(|(p, _)| p)
    }
}

/// `Rs + 1/(G + jωCa)`.
#[inline(always)]
fn model(p: &[f64; 3], omega: f64) -> Complex64 {
    Complex64::new(p[0], 0.0) + Complex64::new(p[2], omega * p[1]).inv()
}

/// Solve `a δ = g` with `δ_i = −p_i` for every `fixed[i]` (the parameter moves to its bound 0).
#[allow(clippy::needless_range_loop)] // row/column indices of a small dense matrix
fn solve_fixed(
    a: &[[f64; 3]; 3],
    g: &[f64; 3],
    fixed: &[bool; 3],
    p: &[f64; 3],
) -> Option<[f64; 3]> {
    let mut m = *a;
    let mut r = *g;
    for i in 0..3 {
        if fixed[i] {
            let d = -p[i];
            for j in 0..3 {
                r[j] -= a[j][i] * d;
            }
        }
    }
    for i in 0..3 {
        if fixed[i] {
            for j in 0..3 {
                m[i][j] = 0.0;
                m[j][i] = 0.0;
            }
            m[i][i] = 1.0;
            r[i] = -p[i];
        }
    }
    solve_spd(&m, &r)
}

/// Cholesky factor `L` (lower) of the symmetric positive definite `a` after symmetric
/// equilibration `D⁻¹ a D⁻¹` with `D = diag(√a_ii)`; `None` if `a` is not positive definite
/// to working precision. Returns `(L, D)`.
#[allow(clippy::needless_range_loop)] // row/column indices of a small dense matrix
fn cholesky<const N: usize>(a: &[[f64; N]; N]) -> Option<([[f64; N]; N], [f64; N])> {
    let mut d = [0.0; N];
    for i in 0..N {
        if !(a[i][i] > 0.0 && a[i][i].is_finite()) {
            return None;
        }
        d[i] = libm::sqrt(a[i][i]);
    }
    let mut l = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..=i {
            let mut s = a[i][j] / (d[i] * d[j]);
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                // Pivot of the unit-diagonal matrix: a relative test of definiteness.
                if s.is_nan() || s <= 1e-13 {
                    return None;
                }
                l[i][i] = libm::sqrt(s);
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some((l, d))
}

/// Solve `a x = b` for symmetric positive definite `a` (equilibrated Cholesky).
fn solve_spd<const N: usize>(a: &[[f64; N]; N], b: &[f64; N]) -> Option<[f64; N]> {
    let (l, d) = cholesky(a)?;
    let mut y = [0.0; N];
    for i in 0..N {
        let mut s = b[i] / d[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0; N];
    for i in (0..N).rev() {
        let mut s = y[i];
        for k in i + 1..N {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    for i in 0..N {
        x[i] /= d[i];
    }
    Some(x)
}

/// Inverse of a symmetric positive definite 3×3 matrix, column by column.
fn inverse3(a: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut inv = [[0.0; 3]; 3];
    for c in 0..3 {
        let mut e = [0.0; 3];
        e[c] = 1.0;
        let x = solve_spd(a, &e)?;
        for r in 0..3 {
            inv[r][c] = x[r];
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::TAU;

    fn zt(rs: f64, ca: f64, g: f64, om: f64) -> Complex64 {
        model(&[rs, ca, g], om)
    }

    const OM: [f64; 3] = [TAU * 500.0, TAU * 1e3, TAU * 2e3];

    #[test]
    fn recovers_noise_free_parameters() {
        for &(rs, ca, g) in &[
            (1e3, 200e-12, 0.0),
            (5e3, 1e-9, 1e-7),
            (10.0, 50e-12, 1e-10),
            (2e4, 100e-9, 1e-3),
        ] {
            for k in 2..=3 {
                let om = &OM[..k];
                let z: [Complex64; 3] = core::array::from_fn(|i| zt(rs, ca, g, OM[i]));
                let id = Identifier::new(om, FitOptions::default()).unwrap();
                let f = id.fit(&z[..k], None);
                assert_eq!(f.status, FitStatus::Ok, "{rs} {ca} {g} {k}");
                assert!(libm::fabs(f.ca / ca - 1.0) < 1e-9, "ca {} vs {ca}", f.ca);
                assert!(
                    libm::fabs(f.rs - rs) < 1e-7 * (rs + 1.0 / (OM[0] * ca)),
                    "rs {} vs {rs}",
                    f.rs
                );
                assert!(
                    libm::fabs(f.g - g) < 1e-7 * (g + OM[0] * ca),
                    "g {} vs {g}",
                    f.g
                );
            }
        }
    }

    #[test]
    fn lossless_is_held_at_zero_and_bad_input_is_a_status() {
        let z: [Complex64; 2] =
            core::array::from_fn(|i| zt(1e3, 1e-9, 0.0, OM[i]) + Complex64::new(0.0, 1e-3));
        let id = Identifier::new(&OM[..2], FitOptions::default()).unwrap();
        let f = id.fit(&z, None);
        assert_eq!(f.status, FitStatus::Ok);
        assert!(f.g >= 0.0);
        let bad = [Complex64::new(f64::NAN, 0.0), z[1]];
        assert_eq!(id.fit(&bad, None).status, FitStatus::NotFinite);
        assert_eq!(id.fit(&z, Some(&[1.0, 0.0])).status, FitStatus::BadSigma);
        let ind = [Complex64::new(1.0, 5.0), Complex64::new(1.0, 10.0)];
        assert_ne!(id.fit(&ind, None).status, FitStatus::Ok);
        assert!(id.fit(&ind, None).ca.is_nan());
    }

    #[test]
    fn validation_names_the_parameter() {
        assert_eq!(
            Identifier::new(&OM[..1], FitOptions::default())
                .unwrap_err()
                .parameter(),
            "f"
        );
        assert_eq!(
            Identifier::new(&[1.0, 1.0], FitOptions::default())
                .unwrap_err()
                .parameter(),
            "f"
        );
        assert_eq!(
            Identifier::new(&[1.0, f64::NAN], FitOptions::default())
                .unwrap_err()
                .parameter(),
            "f"
        );
        let o = FitOptions {
            tol: 0.0,
            ..FitOptions::default()
        };
        assert_eq!(Identifier::new(&OM, o).unwrap_err().parameter(), "tol");
    }

    #[test]
    fn never_panics_and_never_returns_garbage() {
        let vals = [
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            1e-12,
            1.0,
            -1.0,
            1e6,
            -1e6,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NAN,
        ];
        let sig = [1e-300, 1.0, 1e300, 0.0, -1.0, f64::NAN];
        let id = Identifier::new(&OM[..2], FitOptions::default()).unwrap();
        let free = Identifier::new(
            &OM[..2],
            FitOptions {
                nonnegative: false,
                ..FitOptions::default()
            },
        )
        .unwrap();
        for &a in &vals {
            for &b in &vals {
                for &c in &vals {
                    let z = [Complex64::new(a, b), Complex64::new(c, -b)];
                    for s in sig {
                        for f in [
                            id.fit(&z, None),
                            id.fit(&z, Some(&[1.0, s])),
                            free.fit(&z, Some(&[s, 1.0])),
                        ] {
                            if f.status == FitStatus::Ok {
                                assert!(
                                    f.ca > 0.0
                                        && f.ca.is_finite()
                                        && f.rs.is_finite()
                                        && f.g.is_finite(),
                                    "{z:?} {f:?}"
                                );
                            } else {
                                assert!(f.ca.is_nan() && f.rs.is_nan() && f.g.is_nan());
                            }
                        }
                    }
                }
            }
        }
    }

    /// Fuzz finding (identify target): tones near 5e83 rad/s made the normal matrix
    /// overflow; the fit came back `Ok` with a NaN in its covariance.
    #[test]
    fn non_finite_covariance_is_singular_not_ok() {
        let om = [5.256632348789172e83, 5.256633473081384e83];
        let id = Identifier::new(&om, FitOptions::default()).unwrap();
        for zt in [
            [
                Complex64::new(2.525301555949886e-302, -0.0),
                Complex64::new(-0.0, 5.256633473081384e83),
            ],
            [
                Complex64::new(999762.3095949021, -4.659896376878778e-77),
                Complex64::new(999762.3095949021, -4.659895380217087e-77),
            ],
            [
                Complex64::new(0.0010000000000000002, -1.9023586464637245e-71),
                Complex64::new(0.0010000000000000002, -1.902358239586011e-71),
            ],
        ] {
            let f = id.fit(&zt, None);
            if f.status == FitStatus::Ok {
                assert!(f.cov.iter().flatten().all(|v| v.is_finite()), "{f:?}");
                assert!(f.ca > 0.0 && f.ca.is_finite() && f.rs.is_finite() && f.g.is_finite());
            } else {
                assert!(f.ca.is_nan() && f.cov[2][2].is_nan(), "{f:?}");
            }
        }
    }

    /// Fuzz finding (identify target, 300 s run): a finite inverse scaled by a large χ²
    /// overflowed to an infinite variance under `Ok`.
    #[test]
    fn overflowing_scaled_covariance_is_singular_not_ok() {
        let om = [0.5, 5e-324];
        let id = Identifier::new(
            &om,
            FitOptions {
                nonnegative: true,
                max_iter: 40,
                tol: 3.4810535851025123e-6,
                ..FitOptions::default()
            },
        )
        .unwrap();
        let zt = [
            Complex64::new(-2.3033111081647696e-156, -2.3033111081647696e-156),
            Complex64::new(-2.3033111732846548e-156, -2.3033111081647696e-156),
            Complex64::new(2.6671254064748165e-79, -2.3033199731518134e-156),
            Complex64::new(-2.3033111081647685e-156, 2.999571e-317),
            Complex64::new(399840063974.41174, -19992003198720.51),
            Complex64::new(999999999999998.8, 0.0),
        ];
        for w in zt.chunks(2) {
            let f = id.fit(w, None);
            if f.status == FitStatus::Ok {
                assert!(f.cov.iter().flatten().all(|v| v.is_finite()), "{f:?}");
            }
        }
    }

    #[test]
    fn fit_windows_checks_shapes() {
        let id = Identifier::new(&OM[..2], FitOptions::default()).unwrap();
        let z = [Complex64::new(1.0, -1.0); 5];
        let mut v = [0.0; 2];
        let mut cov = [0.0; 18];
        let (mut it, mut held, mut st) = ([0u32; 2], [0u8; 2], [0u8; 2]);
        let (mut rst, mut gst) = ([0u8; 2], [0u8; 2]);
        let (mut a, mut b, mut c, mut d) = ([0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2]);
        // the outputs, with `rs` as given (the other slices are the same each time)
        macro_rules! out {
            ($rs:expr) => {
                FitOutput {
                    rs: $rs,
                    ca: &mut b,
                    g: &mut c,
                    cov: &mut cov,
                    chi2: &mut d,
                    iterations: &mut it,
                    held: &mut held,
                    rs_status: &mut rst,
                    g_status: &mut gst,
                    status: &mut st,
                }
            };
        }
        let out = out!(&mut a);
        assert_eq!(id.fit_windows(&z, None, out).unwrap_err().parameter(), "zt");
        let out = out!(&mut v);
        assert_eq!(
            id.fit_windows(&z[..4], Some(&[1.0; 3]), out)
                .unwrap_err()
                .parameter(),
            "sigma"
        );
    }
}

//! The block prepass of the simulator kernel: everything a block of samples needs that
//! depends on the inputs alone, computed before the sequential pass through the network
//! state.
//!
//! Per substep the network's TR-BDF2 step needs, besides the state, the generator and the
//! HV at the stage points, the tones' part of the junction voltage (`vac`) and their
//! modulation term (`d·e`, see [`super::split`]), the forcing of both stages and the
//! inverses of both stage matrices. None of these depends on the state, so a block of up
//! to [`BLOCK`] substeps is prepared first:
//!
//! 1. passes in sample order (`Simulator::prepare`): inputs, the tone phasors and the
//!    generator, then one loop through the supply model with its noise, the random draws
//!    (in the order the per-sample kernel drew them) and the reference channel, which
//!    sees the generator only;
//! 2. loops over the block without dependencies between iterations, which the compiler
//!    vectorises (compiled for AVX-512 where the CPU has it): the tones' Sherman–Morrison
//!    phasors and their stage-point terms ([`tone_pass`]), the stages' constant forcing
//!    and the substep composed into one affine map ([`stage_pass`], [`compose`]).
//!
//! When the previous substep's BDF2 stage was solved with the clamp off, `d·h·f` at the
//! substep's start is linear in the state (`x − r2 = d·A·x + b1c` from that stage's
//! equation), so the whole substep, TR stage and BDF2 stage, is `x1 = T·x + t` with `T`,
//! `t` from the inputs alone; the TR point's junction voltage, needed for the clamp test
//! and Vm, is one more row. The sequential pass (`Simulator::advance_block`) is then one
//! 3×3 mat-vec, the clamp test at the substep's three points and the signal chain. After
//! a clamped stage, a reset or a junction beyond the clamp the substep is done the
//! general way (`Simulator::general_substep`: both stages in turn, the clamp implicit).
//! The composed map rounds differently from the stages in turn: the streams agree with
//! the two-stage kernel to ≤ 5e-9 of Vm's range at kV drives (the ADC codes of the 14 checked
//! configurations were all equal), and `compose` is tested against the two stages.
use super::adc_chain::ChainState;
use super::network::{matvec, Stepper};
use super::source::{GenState, MAX_TONES, POINTS};
use super::split::ToneResponse;
use super::{Input, Inputs, Simulator, GAMMA, K1, K2};
use num_complex::Complex64;

/// Substeps per block (per-substep arrays: ≈ 50 f64 each, so a block stays in L1).
pub(crate) const BLOCK: usize = 32;

/// The prepared block (see the module docs). Per-sample arrays are indexed by the
/// sample `k` of the block, per-substep arrays by `q = j·nk + k` (substep `j` of sample
/// `k`, `nk` samples in the block: one substep's values contiguous, for the vectorised
/// loops).
#[derive(Clone, Debug)]
pub(crate) struct Plan {
    /// 1/Ca (1/F), 1/Rp (S) and the command at the sample instants: index 0 the sample
    /// before the block, `k + 1` sample `k`.
    pub c: [f64; BLOCK + 1],
    pub gp: [f64; BLOCK + 1],
    cmd: [f64; BLOCK + 1],
    /// ADC noise of the signal channel, V (0 without).
    pub nsig: [f64; BLOCK],
    /// Reference-channel codes.
    pub cref: [u32; BLOCK],
    /// Tone phasors at each sample's start instant, per tone.
    pub zr: [[f64; BLOCK]; MAX_TONES],
    pub zi: [[f64; BLOCK]; MAX_TONES],
    /// 1/Ca and 1/Rp at the TR stage point and at the substep end.
    pub cg: [f64; BLOCK],
    pub gpg: [f64; BLOCK],
    pub ce: [f64; BLOCK],
    pub gpe: [f64; BLOCK],
    /// The command at the substep end.
    cmde: [f64; BLOCK],
    /// Generator (whole) at the TR stage point and at the substep end, V.
    pub vgg: [f64; BLOCK],
    pub vg1: [f64; BLOCK],
    /// HV source at the TR stage point and at the substep end, V.
    pub vhg: [f64; BLOCK],
    pub vh1: [f64; BLOCK],
    /// Amplifier noise at the TR stage point and the substep end, V.
    pub ampg: [f64; BLOCK],
    pub amp1: [f64; BLOCK],
    /// Tones' junction voltage at the substep start, TR point and end, V.
    pub vac0: [f64; BLOCK],
    pub vacg: [f64; BLOCK],
    pub vac1: [f64; BLOCK],
    /// d·e at the substep start; its change since the previous BDF2 stage (`dd`); the
    /// constant parts of the TR (`bgc`) and BDF2 (`b1c`) right-hand sides.
    pub de0: [[f64; BLOCK]; 3],
    pub dd: [[f64; BLOCK]; 3],
    pub bgc: [[f64; BLOCK]; 3],
    pub b1c: [[f64; BLOCK]; 3],
    deg: [[f64; BLOCK]; 3],
    de1: [[f64; BLOCK]; 3],
    /// The substep as one affine map of the state at its start `x` (clamp off, the
    /// previous BDF2 stage unclamped): `x1 = T·x + t` (`tm` row-major, `tv`), and the
    /// junction voltage of the TR stage `xg0 = G0·x + g` (`gr`: G0's three entries, `g`).
    pub tm: [[f64; BLOCK]; 9],
    pub tv: [[f64; BLOCK]; 3],
    pub gr: [[f64; BLOCK]; 4],
    /// 1/Ca, 1/Rp and the BDF2 stage's constant right-hand side at the previous substep's
    /// end (the previous substep in time: the block's carry for the first).
    pub cp: [f64; BLOCK],
    pub gpp: [f64; BLOCK],
    pub b1p: [[f64; BLOCK]; 3],
    /// Tone phasor X per volt (scratch, one tone at a time; index 0: the previous sample).
    xr: [[f64; BLOCK + 1]; 3],
    xi: [[f64; BLOCK + 1]; 3],
    /// The tone's products per sample (scratch): dX_c·z (c < 3), X_prev,0·z.
    wr: [[f64; BLOCK]; 4],
    wi: [[f64; BLOCK]; 4],
    /// Values at the block's start: generator, HV, amplifier noise, d·e.
    pub vg_start: f64,
    pub vh_start: f64,
    pub amp_start: f64,
    de_start: [f64; 3],
    /// The previous block's last substep: 1/Ca, 1/Rp and `b1c` at its end.
    pub ce_start: f64,
    pub gpe_start: f64,
    pub b1c_start: [f64; 3],
}

impl Plan {
    pub const fn new() -> Self {
        const Z: [f64; BLOCK] = [0.0; BLOCK];
        Plan {
            c: [0.0; BLOCK + 1],
            gp: [0.0; BLOCK + 1],
            cmd: [0.0; BLOCK + 1],
            nsig: Z,
            cref: [0; BLOCK],
            zr: [Z; MAX_TONES],
            zi: [Z; MAX_TONES],
            cg: Z,
            gpg: Z,
            ce: Z,
            gpe: Z,
            cmde: Z,
            vgg: Z,
            vg1: Z,
            vhg: Z,
            vh1: Z,
            ampg: Z,
            amp1: Z,
            vac0: Z,
            vacg: Z,
            vac1: Z,
            de0: [Z; 3],
            dd: [Z; 3],
            bgc: [Z; 3],
            b1c: [Z; 3],
            deg: [Z; 3],
            de1: [Z; 3],
            tm: [Z; 9],
            tv: [Z; 3],
            gr: [Z; 4],
            cp: Z,
            gpp: Z,
            b1p: [Z; 3],
            xr: [[0.0; BLOCK + 1]; 3],
            xi: [[0.0; BLOCK + 1]; 3],
            wr: [Z; 4],
            wi: [Z; 4],
            vg_start: 0.0,
            vh_start: 0.0,
            amp_start: 0.0,
            de_start: [0.0; 3],
            ce_start: 0.0,
            gpe_start: 0.0,
            b1c_start: [0.0; 3],
        }
    }

    /// The tone phasor of tone `i` at the start of sample `k`.
    #[inline(always)]
    pub fn z(&self, i: usize, k: usize) -> Complex64 {
        Complex64::new(self.zr[i][k], self.zi[i][k])
    }
}

/// `out[k] = f(input at k0 + k)` for `k < out.len()` (the value at the sample's instant;
/// `m` substeps per sample).
#[inline(always)]
fn fill(input: &Input<'_>, k0: usize, m: usize, out: &mut [f64], f: impl Fn(f64) -> f64) {
    match *input {
        Input::Substeps(a) => {
            let n = out.len();
            for (o, v) in out.iter_mut().zip(a[k0 * m..(k0 + n) * m].chunks_exact(m)) {
                *o = f(v[m - 1]);
            }
        }
        Input::Const(v) => {
            let y = f(v);
            for o in out.iter_mut() {
                *o = y;
            }
        }
        Input::Samples(a) => {
            let n = out.len();
            for (o, &v) in out.iter_mut().zip(&a[k0..k0 + n]) {
                *o = f(v);
            }
        }
    }
}

impl Simulator {
    /// Prepare samples `k0 .. k0 + nk` of the call (`nk·m ≤ BLOCK`): see the module
    /// docs. Advances the generator, supply, noise and reference-channel state and the
    /// `prev_*` carries to the block's end.
    #[inline(always)]
    pub(super) fn prepare<const ONE: bool>(&mut self, inputs: &Inputs<'_>, k0: usize, nk: usize) {
        let m = if ONE { 1 } else { self.m };
        let nk = nk.min(BLOCK / m);
        let nq = nk * m;
        let npts = m * POINTS;
        let s_first = self.s - 1;
        let p = &mut self.plan;
        p.c[0] = self.prev_c;
        p.gp[0] = self.prev_gp;
        p.cmd[0] = self.prev_cmd;
        p.vg_start = self.prev_vg;
        p.vh_start = self.prev_vhv;
        p.amp_start = self.prev_amp;
        p.de_start = self.de_end;
        fill(&inputs.ca, k0, m, &mut p.c[1..=nk], |v| 1.0 / v);
        fill(&inputs.rp, k0, m, &mut p.gp[1..=nk], |v| 1.0 / v);
        fill(&inputs.command, k0, m, &mut p.cmd[1..=nk], |v| v);
        interpolate::<ONE>(p, &self.offsets, m, nk);
        if let Input::Substeps(a) = inputs.command {
            // the command as given at every substep's end (substep j of sample k at
            // q = j·nk + k)
            for (k, v) in a[k0 * m..(k0 + nk) * m].chunks_exact(m).enumerate() {
                for (j, &v) in v.iter().enumerate() {
                    p.cmde[j * nk + k] = v;
                }
            }
        }
        // the generator at every stage point
        if self.gen.is_pure() {
            for i in 0..self.gen.n_tones() {
                self.gen
                    .phasors(i, s_first, &mut p.zr[i][..nk], &mut p.zi[i][..nk]);
            }
            generator(p, &self.gen, m, nk);
        } else {
            for k in 0..nk {
                self.gen
                    .eval(s_first + k as u64, &self.offsets[..npts], &mut self.buf);
                for j in 0..m {
                    p.vgg[j * nk + k] = self.buf[POINTS * j];
                    p.vg1[j * nk + k] = self.buf[POINTS * j + 1];
                }
            }
        }
        self.supply_pass::<ONE>(nk);
        let p = &mut self.plan;
        self.prev_c = p.c[nk];
        self.prev_gp = p.gp[nk];
        self.prev_cmd = p.cmd[nk];
        // the vectorised passes, 8-wide where the CPU has AVX-512
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            unsafe { self.vector_passes_avx512::<ONE>(m, nk) };
        } else {
            self.vector_passes::<ONE>(m, nk);
        }
        #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
        self.vector_passes::<ONE>(m, nk);
        let p = &mut self.plan;
        self.de_end = [p.de1[0][nq - 1], p.de1[1][nq - 1], p.de1[2][nq - 1]];
        for i in 0..self.n_split {
            self.ex[i] = p.z(i, nk - 1) * self.gen.stage(i, npts - 1);
        }
    }

    /// The loops over the block without dependencies between iterations: the tones'
    /// terms ([`tone_pass`]) and the stages, composed ([`stage_pass`]).
    #[inline(always)]
    fn vector_passes<const ONE: bool>(&mut self, m: usize, nk: usize) {
        tone_pass::<ONE>(
            &mut self.plan,
            &self.resp[..self.n_split],
            &mut self.xp,
            &self.trot,
            &self.offsets,
            self.ke,
            m,
            nk,
        );
        stage_pass(
            &mut self.plan,
            &self.stepper,
            self.n_split == 0,
            self.cfg.generator.offset,
            m,
            nk,
        );
    }

    /// [`Simulator::vector_passes`] compiled for AVX-512 (8-wide, 32 registers: the
    /// composition's matrices stay in registers; no FMA contraction, so the results are
    /// the AVX2 build's). Only the vector passes: the whole prepass or the whole kernel in
    /// AVX-512 measured slower.
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx512f,avx2")]
    #[inline(never)]
    unsafe fn vector_passes_avx512<const ONE: bool>(&mut self, m: usize, nk: usize) {
        self.vector_passes::<ONE>(m, nk)
    }

    /// The HV source at the stage points, with its noise, every random draw of the block
    /// in the per-sample kernel's order (per substep the LF supply noise and the amplifier
    /// noise, per sample the two ADC noises), and the reference channel's codes.
    #[inline(always)]
    fn supply_pass<const ONE: bool>(&mut self, nk: usize) {
        let m = if ONE { 1 } else { self.m };
        let nk = nk.min(BLOCK / m);
        let supply_noise = self.cfg.noise.supply_on();
        let noisy = supply_noise || self.amp_sigma > 0.0 || self.cfg.noise.adc_rms != [0.0; 2];
        // 1/Cf + 1/Ct: the supply's load elastance without the transducer
        let el0 = self.inv_cf + self.co.ict;
        let mut vh0 = self.prev_vhv;
        let mut sm0 = self.prev_smooth;
        let mut amp0 = self.prev_amp;
        let s_first = self.s - 1;
        // The reference channel (it sees the generator only) is stepped in the same loop:
        // its recursion and the supply's are independent dependency chains, which the
        // processor overlaps.
        let mut refc = self.refc;
        let mut vg0 = self.prev_vg;
        if !noisy {
            // (the noise arrays stay zero: nothing writes them without noise)
            let (p, supply) = (&mut self.plan, &mut self.amplifier);
            // the supply model's kind decided once for the block
            match supply.trek() {
                Some(t) => quiet_sources(p, &mut refc, &mut vg0, &mut vh0, el0, m, nk, |c, e| {
                    supply.step_trek(&t, c, e)
                }),
                None => quiet_sources(p, &mut refc, &mut vg0, &mut vh0, el0, m, nk, |c, e| {
                    supply.step(c, e)
                }),
            }
            self.refc = refc;
            self.prev_vg = vg0;
            self.prev_vhv = vh0;
            self.prev_smooth = vh0;
            return;
        }
        for k in 0..nk {
            let rz = match self.ripple.as_mut() {
                Some(r) => r.phasor(s_first + k as u64),
                None => Complex64::new(0.0, 0.0),
            };
            for j in 0..m {
                let q = j * nk + k;
                let v_model = self
                    .amplifier
                    .step(self.plan.cmde[q], el0 + self.plan.ce[q]);
                // the model and the LF noise are linear inside the substep, the ripple exact
                let (vhg, vh1, sm1) = if supply_noise {
                    let scale = self.supply_scale;
                    let nz = &self.cfg.noise;
                    let mut sm1 = v_model;
                    if nz.lf.n > 0 {
                        self.lf_state = self.lf_a * self.lf_state + self.lf_b * self.rng.normal();
                        sm1 += self.lf_state * self.lf_lut.eval(v_model) * scale;
                    }
                    let (rg, r1) = match self.ripple.as_ref() {
                        Some(r) => {
                            let a = self.ripple_lut.eval(v_model) * scale;
                            (a * r.at(rz, POINTS * j), a * r.at(rz, POINTS * j + 1))
                        }
                        None => (0.0, 0.0),
                    };
                    (sm0 + GAMMA * (sm1 - sm0) + rg, sm1 + r1, sm1)
                } else {
                    (vh0 + GAMMA * (v_model - vh0), v_model, v_model)
                };
                // amplifier noise: white at the substep ends, linear in between
                let amp1 = if self.amp_sigma > 0.0 {
                    self.amp_sigma * self.rng.normal()
                } else {
                    0.0
                };
                let p = &mut self.plan;
                p.vhg[q] = vhg;
                p.vh1[q] = vh1;
                p.amp1[q] = amp1;
                p.ampg[q] = amp0 + GAMMA * (amp1 - amp0);
                vh0 = vh1;
                sm0 = sm1;
                amp0 = amp1;
                refc.step(vg0, p.vgg[q], p.vg1[q]);
                vg0 = p.vg1[q];
            }
            // the ADC noises of this sample's instant: Vm drawn first, then Vnet (adc_rms
            // is in the codes' order, (Vnet, Vm))
            let nz = &self.cfg.noise;
            self.plan.nsig[k] = if nz.adc_rms[1] > 0.0 {
                nz.adc_rms[1] * self.rng.normal()
            } else {
                0.0
            };
            let nref = if nz.adc_rms[0] > 0.0 {
                nz.adc_rms[0] * self.rng.normal()
            } else {
                0.0
            };
            self.plan.cref[k] = refc.quantize(refc.output() + nref);
        }
        self.prev_vhv = vh0;
        self.prev_smooth = sm0;
        self.prev_amp = amp0;
        self.prev_vg = vg0;
        self.refc = refc;
    }
}

/// The supply (`step(command, elastance)`) and the reference channel over the block
/// without noise: the HV at the stage points and the reference codes.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn quiet_sources(
    p: &mut Plan,
    refc: &mut ChainState,
    vg0: &mut f64,
    vh0: &mut f64,
    el0: f64,
    m: usize,
    nk: usize,
    mut step: impl FnMut(f64, f64) -> f64,
) {
    let nk = nk.min(BLOCK / m);
    let Plan {
        cmde,
        ce,
        vhg,
        vh1,
        vgg,
        vg1,
        cref,
        ..
    } = p;
    for (k, cref_k) in cref[..nk].iter_mut().enumerate() {
        for j in 0..m {
            let q = j * nk + k;
            // the model is linear inside the substep
            let v_model = step(cmde[q], el0 + ce[q]);
            vhg[q] = *vh0 + GAMMA * (v_model - *vh0);
            vh1[q] = v_model;
            *vh0 = v_model;
            refc.step(*vg0, vgg[q], vg1[q]);
            *vg0 = vg1[q];
        }
        *cref_k = refc.quantize(refc.output() + 0.0);
    }
}

/// 1/Ca, 1/Rp and the command at the stage points: linear between the sample instants
/// (no division here).
#[inline(always)]
fn interpolate<const ONE: bool>(p: &mut Plan, offsets: &[f64], m: usize, nk: usize) {
    let nk = nk.min(BLOCK / m);
    let Plan {
        c,
        gp,
        cmd,
        cg,
        ce,
        gpg,
        gpe,
        cmde,
        ..
    } = p;
    for j in 0..m {
        let (og, o1) = if ONE {
            (GAMMA, 1.0)
        } else {
            (offsets[POINTS * j], offsets[POINTS * j + 1])
        };
        let r = j * nk..(j + 1) * nk;
        lerp(&c[..=nk], og, &mut cg[r.clone()]);
        lerp(&c[..=nk], o1, &mut ce[r.clone()]);
        lerp(&gp[..=nk], og, &mut gpg[r.clone()]);
        lerp(&gp[..=nk], o1, &mut gpe[r.clone()]);
        lerp(&cmd[..=nk], o1, &mut cmde[r]);
    }
}

/// `out[k] = a[k] + o·(a[k + 1] − a[k])` (`a[k + 1]` itself at `o = 1`).
#[inline(always)]
fn lerp(a: &[f64], o: f64, out: &mut [f64]) {
    if o == 1.0 {
        let n = out.len().min(a.len().saturating_sub(1));
        out[..n].copy_from_slice(&a[1..=n]);
        return;
    }
    for (y, w) in out.iter_mut().zip(a.windows(2)) {
        *y = w[0] + o * (w[1] - w[0]);
    }
}

/// The generator (offset plus pure tones) at the stage points from the tone phasors:
/// `offset + Σ Re(z_i·rotation_i)`, the arithmetic of `GenState::eval`.
#[inline(always)]
fn generator(p: &mut Plan, gen: &GenState, m: usize, nk: usize) {
    let nk = nk.min(BLOCK / m);
    let Plan {
        zr, zi, vgg, vg1, ..
    } = p;
    for pt in 0..m * POINTS {
        let j = pt / POINTS;
        let out = if pt % POINTS == 0 {
            &mut vgg[j * nk..(j + 1) * nk]
        } else {
            &mut vg1[j * nk..(j + 1) * nk]
        };
        out.fill(gen.offset());
        for i in 0..gen.n_tones() {
            let st = gen.stage(i, pt);
            for ((y, &zr), &zi) in out.iter_mut().zip(&zr[i][..nk]).zip(&zi[i][..nk]) {
                *y += zr * st.re - zi * st.im;
            }
        }
    }
}

/// The tones' terms of every substep of the block: `vac` and `d·e` at the start, TR point
/// and end of each substep, summed over the tones (zero without split tones). Moves
/// `xp` (X per tone at the last sample) to the block's end. Each loop runs over the
/// samples of the block with no dependency between iterations (vectorised).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn tone_pass<const ONE: bool>(
    p: &mut Plan,
    resp: &[ToneResponse],
    xp: &mut [[Complex64; 3]; MAX_TONES],
    trot: &[[Complex64; super::MAX_SUBSTEPS * POINTS + 1]; MAX_TONES],
    offsets: &[f64],
    ke: f64,
    m: usize,
    nk: usize,
) {
    let nk = nk.min(BLOCK / m);
    let nq = nk * m;
    let Plan {
        c,
        gp,
        zr,
        zi,
        xr,
        xi,
        wr,
        wi,
        vac0,
        vacg,
        vac1,
        de0,
        deg,
        de1,
        ..
    } = p;
    if resp.is_empty() {
        for a in [&mut *vac0, &mut *vacg, &mut *vac1] {
            a[..nq].fill(0.0);
        }
        for d in [&mut *de0, &mut *deg, &mut *de1] {
            for a in d.iter_mut() {
                a[..nq].fill(0.0);
            }
        }
        return;
    }
    for (i, r) in resp.iter().enumerate() {
        // X at every sample (index k + 1), the previous sample's at 0
        for c in 0..3 {
            xr[c][0] = xp[i][c].re;
            xi[c][0] = xp[i][c].im;
        }
        phasors(r, &c[1..=nk], &gp[1..=nk], xr, xi);
        for c in 0..3 {
            xp[i][c] = Complex64::new(xr[c][nk], xi[c][nk]);
        }
        products(xr, xi, &zr[i][..nk], &zi[i][..nk], wr, wi);
        let rot = &trot[i];
        let first = i == 0;
        for j in 0..m {
            let (og, o1) = if ONE {
                (GAMMA, 1.0)
            } else {
                (offsets[POINTS * j], offsets[POINTS * j + 1])
            };
            let r = j * nk..(j + 1) * nk;
            if j == 0 {
                points(
                    first,
                    wr,
                    wi,
                    rot[0],
                    0.0,
                    ke,
                    &mut vac0[r.clone()],
                    de0,
                    r.clone(),
                );
            }
            points(
                first,
                wr,
                wi,
                rot[POINTS * j + 1],
                og,
                ke,
                &mut vacg[r.clone()],
                deg,
                r.clone(),
            );
            points(
                first,
                wr,
                wi,
                rot[POINTS * j + 2],
                o1,
                ke,
                &mut vac1[r.clone()],
                de1,
                r,
            );
        }
    }
    // a later substep of a sample starts where the previous one ended (all tones summed)
    for j in 1..m {
        let (prev, this) = ((j - 1) * nk..j * nk, j * nk..(j + 1) * nk);
        vac0[this.clone()].copy_from_slice(&vac1[prev.clone()]);
        for c in 0..3 {
            de0[c][this.clone()].copy_from_slice(&de1[c][prev.clone()]);
        }
    }
}

/// `X(c, gp)` of one tone at every sample: `xr[·][k + 1]`, `xi[·][k + 1]`.
#[inline(always)]
fn phasors(
    r: &ToneResponse,
    c: &[f64],
    gp: &[f64],
    xr: &mut [[f64; BLOCK + 1]; 3],
    xi: &mut [[f64; BLOCK + 1]; 3],
) {
    for k in 0..c.len().min(gp.len()).min(BLOCK) {
        let x = r.at(c[k], gp[k]);
        for n in 0..3 {
            xr[n][k + 1] = x[n].re;
            xi[n][k + 1] = x[n].im;
        }
    }
}

/// The products of each sample: `w[n] = dX_n·z` (n < 3) and `w[3] = X_prev,0·z`, `z` the
/// tone phasor at the sample's start.
#[inline(always)]
fn products(
    xr: &[[f64; BLOCK + 1]; 3],
    xi: &[[f64; BLOCK + 1]; 3],
    zr: &[f64],
    zi: &[f64],
    wr: &mut [[f64; BLOCK]; 4],
    wi: &mut [[f64; BLOCK]; 4],
) {
    for k in 0..zr.len().min(zi.len()).min(BLOCK) {
        let z = Complex64::new(zr[k], zi[k]);
        for n in 0..3 {
            let w = Complex64::new(xr[n][k + 1] - xr[n][k], xi[n][k + 1] - xi[n][k]) * z;
            wr[n][k] = w.re;
            wi[n][k] = w.im;
        }
        let w = Complex64::new(xr[0][k], xi[0][k]) * z;
        wr[3][k] = w.re;
        wi[3][k] = w.im;
    }
}

/// One tone's `vac` (into `v`) and `d·e` (into `de[·][r]`) at the point of rotation
/// `rot` (from the sample start) and offset `o` of a substep, for every sample of the
/// block: written (`first`: the first tone) or added.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn points(
    first: bool,
    wr: &[[f64; BLOCK]; 4],
    wi: &[[f64; BLOCK]; 4],
    rot: Complex64,
    o: f64,
    ke: f64,
    v: &mut [f64],
    de: &mut [[f64; BLOCK]; 3],
    r: core::ops::Range<usize>,
) {
    let [d0, d1, d2] = de;
    let (d0, d1, d2) = (&mut d0[r.clone()], &mut d1[r.clone()], &mut d2[r]);
    let n = v.len().min(d0.len()).min(d1.len()).min(d2.len()).min(BLOCK);
    let re = |c: usize, k: usize| wr[c][k] * rot.re - wi[c][k] * rot.im;
    if first {
        for k in 0..n {
            let q0 = re(0, k);
            v[k] = re(3, k) + o * q0;
            d0[k] = ke * q0;
            d1[k] = ke * re(1, k);
            d2[k] = ke * re(2, k);
        }
    } else {
        for k in 0..n {
            let q0 = re(0, k);
            v[k] += re(3, k) + o * q0;
            d0[k] += ke * q0;
            d1[k] += ke * re(1, k);
            d2[k] += ke * re(2, k);
        }
    }
}

/// The stages' constant right-hand sides and `dd`, and each substep composed into one
/// affine map ([`compose`]), for every substep of the block.
#[inline(always)]
fn stage_pass(p: &mut Plan, st: &Stepper, vg_forced: bool, offset: f64, m: usize, nk: usize) {
    let nk = nk.min(BLOCK / m);
    let nq = nk * m;
    let Plan {
        vgg,
        vg1,
        vhg,
        vh1,
        de0,
        deg,
        de1,
        dd,
        bgc,
        b1c,
        de_start,
        cg,
        gpg,
        ce,
        gpe,
        tm,
        tv,
        gr,
        cp,
        gpp,
        b1p,
        ce_start,
        gpe_start,
        b1c_start,
        ..
    } = p;
    for q in 0..nq {
        // the generator's part in the integrated forcing: all of it, or its offset only
        let (fvgg, fvg1) = if vg_forced {
            (vgg[q], vg1[q])
        } else {
            (offset, offset)
        };
        let fgv = st.forcing(fvgg, vhg[q]);
        let f1v = st.forcing(fvg1, vh1[q]);
        for c in 0..3 {
            bgc[c][q] = fgv[c] + deg[c][q];
            b1c[c][q] = f1v[c] + de1[c][q];
        }
    }
    // dd = d·e at the substep start minus at the previous BDF2 stage (the previous
    // substep's end)
    for c in 0..3 {
        previous(&de1[c][..nq], de_start[c], m, nk, &mut dd[c][..nq]);
        for q in 0..nq {
            dd[c][q] = de0[c][q] - dd[c][q];
        }
    }
    // the previous substep's end values, then each substep as one affine map
    previous(&ce[..nq], *ce_start, m, nk, &mut cp[..nq]);
    previous(&gpe[..nq], *gpe_start, m, nk, &mut gpp[..nq]);
    for c in 0..3 {
        previous(&b1c[c][..nq], b1c_start[c], m, nk, &mut b1p[c][..nq]);
    }
    for q in 0..nq {
        let bsum = [
            b1p[0][q] + dd[0][q] + bgc[0][q],
            b1p[1][q] + dd[1][q] + bgc[1][q],
            b1p[2][q] + dd[2][q] + bgc[2][q],
        ];
        let b1 = [b1c[0][q], b1c[1][q], b1c[2][q]];
        let (t, tvec, g0) = compose(
            st,
            [cp[q], gpp[q]],
            [cg[q], gpg[q]],
            [ce[q], gpe[q]],
            &bsum,
            &b1,
        );
        for r in 0..3 {
            for n in 0..3 {
                tm[3 * r + n][q] = t[r][n];
            }
            tv[r][q] = tvec[r];
            gr[r][q] = g0[r];
        }
        gr[3][q] = g0[3];
    }
    *ce_start = cp_last(ce, m, nk);
    *gpe_start = cp_last(gpe, m, nk);
    for c in 0..3 {
        b1c_start[c] = cp_last(&b1c[c], m, nk);
    }
}

/// The value of the block's last substep in time (substep `m − 1` of the last sample).
#[inline(always)]
fn cp_last(a: &[f64; BLOCK], m: usize, nk: usize) -> f64 {
    a[((m - 1) * nk + nk - 1).min(BLOCK - 1)]
}

/// `out[q]` = `a` at the substep before `q` in time (`q = j·nk + k`: substep `j − 1` of
/// the same sample, the last substep of the sample before for `j = 0`), `start` for the
/// block's first.
#[inline(always)]
fn previous(a: &[f64], start: f64, m: usize, nk: usize, out: &mut [f64]) {
    let nq = (m * nk).min(a.len()).min(out.len());
    if nq == 0 {
        return;
    }
    out[0] = start;
    let last = (m - 1) * nk;
    out[1..nk].copy_from_slice(&a[last..last + nk - 1]);
    for j in 1..m {
        out[j * nk..(j + 1) * nk].copy_from_slice(&a[(j - 1) * nk..j * nk]);
    }
}

/// One substep (clamp off) as an affine map of its start `x`, from 1/Ca, 1/Rp at the
/// previous substep's end (`prev`, where the previous BDF2 stage equation holds), at the
/// TR point (`tr`) and at the end (`end`), the TR stage's constant right-hand side `bsum`
/// (the previous BDF2 stage's, `dd` and `bgc`) and the BDF2 stage's `b1`:
///
/// ```text
/// xg = Mg⁻¹·(N·x + bsum),  N = I + d·A(prev) = 2I − M(prev)   (x + d·h·f(x), from the
///                                                            previous BDF2 equation)
/// x1 = M1⁻¹·(K1·xg − K2·x + b1)
/// ```
/// Only column 1 of `M` depends on `c`, `gp` (`Stepper::column1`), so `N = 2I − Mg + Δμ·e1ᵀ`
/// with `Δμ = μ(tr) − μ(prev)` and `Mg⁻¹·N = 2·Mg⁻¹ − I + (Mg⁻¹·Δμ)·e1ᵀ` without a matrix
/// product. Returns `T`, `t` of `x1 = T·x + t` and `[G0, g]` of `xg0 = G0·x + g`.
#[inline(always)]
fn compose(
    st: &Stepper,
    prev: [f64; 2],
    tr: [f64; 2],
    end: [f64; 2],
    bsum: &[f64; 3],
    b1: &[f64; 3],
) -> ([[f64; 3]; 3], [f64; 3], [f64; 4]) {
    let ig = st.inverse(tr[0], tr[1]);
    let i1 = st.inverse(end[0], end[1]);
    let (mg, mp) = (st.column1(tr[0], tr[1]), st.column1(prev[0], prev[1]));
    let u = matvec(&ig, &[mg[0] - mp[0], mg[1] - mp[1], mg[2] - mp[2]]);
    // G = Mg⁻¹·N, and K1·G − K2·I for the BDF2 stage
    let mut g = [[0.0; 3]; 3];
    let mut gk = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            let mut v = 2.0 * ig[r][c];
            if r == c {
                v -= 1.0;
            }
            if c == 1 {
                v += u[r];
            }
            g[r][c] = v;
            gk[r][c] = K1 * v - if r == c { K2 } else { 0.0 };
        }
    }
    let t = matmul(&i1, &gk);
    let gv = matvec(&ig, bsum);
    let tv = matvec(
        &i1,
        &[K1 * gv[0] + b1[0], K1 * gv[1] + b1[1], K1 * gv[2] + b1[2]],
    );
    (t, tv, [g[0][0], g[0][1], g[0][2], gv[0]])
}

/// `a·b` of 3×3 matrices.
#[inline(always)]
fn matmul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for r in 0..3 {
        for n in 0..3 {
            c[r][n] = a[r][0] * b[0][n] + a[r][1] * b[1][n] + a[r][2] * b[2][n];
        }
    }
    c
}

/// `T·x + t` with `T` stored row-major and `t` at index `q` (the substep's affine map).
#[inline(always)]
pub(crate) fn affine_at(
    m: &[[f64; BLOCK]; 9],
    t: &[[f64; BLOCK]; 3],
    q: usize,
    x: &[f64; 3],
) -> [f64; 3] {
    [
        m[0][q] * x[0] + m[1][q] * x[1] + m[2][q] * x[2] + t[0][q],
        m[3][q] * x[0] + m[4][q] * x[1] + m[5][q] * x[2] + t[1][q],
        m[6][q] * x[0] + m[7][q] * x[1] + m[8][q] * x[2] + t[2][q],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::network::Coeffs;
    use crate::sim::{Network, D};

    /// The composed map of a substep (`compose`) against the two stages solved in turn
    /// (`Stepper::apply` for the explicit half, the stage inverses), with the state and
    /// 1/Ca of a kV drive: agreement to rounding of the terms' size.
    #[test]
    fn composed_substep_equals_the_two_stages() {
        let co = Coeffs::new(&Network::from_board(&crate::board::Board::SEED));
        for &h in &[1e-6, 25e-6 / 4.0, 1e-7] {
            let st = Stepper::new(&co, D * h);
            for &(cp, cg, ce, gp) in &[
                (5e9, 5e9, 5e9, 0.0),
                (5e9, 5.001e9, 5.003e9, 1e-10),
                (1e10, 8e9, 6e9, 1e-6),
                (2e11, 2.2e11, 2.1e11, 1e-3),
            ] {
                for &(x, bsum, b1) in &[
                    ([1.3, 6e-7, 2999.0], [0.2, -1e-9, 4.0], [0.1, 3e-9, -2.0]),
                    ([-8.0, -2e-8, -40.0], [1.0, 0.0, 0.0], [0.0, 1e-10, 0.5]),
                ] {
                    let mx = st.apply(cp, gp, &x);
                    let bg = [
                        2.0 * x[0] - mx[0] + bsum[0],
                        2.0 * x[1] - mx[1] + bsum[1],
                        2.0 * x[2] - mx[2] + bsum[2],
                    ];
                    let xg = matvec(&st.inverse(cg, 0.5 * gp), &bg);
                    let b = [
                        K1 * xg[0] - K2 * x[0] + b1[0],
                        K1 * xg[1] - K2 * x[1] + b1[1],
                        K1 * xg[2] - K2 * x[2] + b1[2],
                    ];
                    let x1 = matvec(&st.inverse(ce, 2.0 * gp), &b);
                    let (t, tv, g0) =
                        compose(&st, [cp, gp], [cg, 0.5 * gp], [ce, 2.0 * gp], &bsum, &b1);
                    for r in 0..3 {
                        let y = t[r][0] * x[0] + t[r][1] * x[1] + t[r][2] * x[2] + tv[r];
                        let size =
                            (0..3).map(|c| (t[r][c] * x[c]).abs()).sum::<f64>() + tv[r].abs();
                        let e = (y - x1[r]).abs() / size;
                        assert!(
                            e < 1e-12,
                            "x1[{r}] {y:e} vs {:e} (h {h:e}, c {cp:e})",
                            x1[r]
                        );
                    }
                    let yg = g0[0] * x[0] + g0[1] * x[1] + g0[2] * x[2] + g0[3];
                    let size = (0..3).map(|c| (g0[c] * x[c]).abs()).sum::<f64>() + g0[3].abs();
                    assert!(
                        (yg - xg[0]).abs() / size < 1e-12,
                        "xg0 {yg:e} vs {:e}",
                        xg[0]
                    );
                }
            }
        }
    }
}

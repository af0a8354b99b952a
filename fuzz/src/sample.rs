//! Sample values of every dtype the detector accepts, drawn by the fuzzer.
use crate::any_f64;
use arbitrary::Unstructured;
use selfsense_core::demod::Sample;

/// A [`Sample`] the fuzzer can draw, with a poison value for float types.
pub trait FuzzSample: Sample {
    /// One value (any bit pattern for floats, with NaN/inf when `poison` allows).
    fn draw(u: &mut Unstructured<'_>, finite: bool) -> Self;
    /// A value the detector must reject (NaN), for float types.
    fn poison() -> Option<Self>;
    /// `v` converted as `as` converts (saturating for integers, inf beyond f32's range).
    fn from_f64(v: f64) -> Self;
}

macro_rules! int_draw {
    ($($t:ty),*) => {$(
        impl FuzzSample for $t {
            fn draw(u: &mut Unstructured<'_>, _finite: bool) -> Self {
                u.arbitrary::<$t>().unwrap_or(0)
            }
            fn poison() -> Option<Self> {
                None
            }
            fn from_f64(v: f64) -> Self {
                v as $t
            }
        }
    )*};
}
int_draw!(i16, u16, i32, u32);

impl FuzzSample for f64 {
    fn draw(u: &mut Unstructured<'_>, finite: bool) -> Self {
        let v = any_f64(u);
        if finite && !v.is_finite() {
            0.0
        } else {
            v
        }
    }
    fn poison() -> Option<Self> {
        Some(f64::NAN)
    }
    fn from_f64(v: f64) -> Self {
        v
    }
}

impl FuzzSample for f32 {
    fn draw(u: &mut Unstructured<'_>, finite: bool) -> Self {
        let v = f32::from_bits(u.arbitrary::<u32>().unwrap_or(0));
        if finite && !v.is_finite() {
            0.0
        } else {
            v
        }
    }
    fn poison() -> Option<Self> {
        Some(f32::INFINITY)
    }
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}

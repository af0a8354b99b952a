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
}

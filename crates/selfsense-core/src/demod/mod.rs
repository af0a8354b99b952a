//! Phase detection: the streaming single-bin DFT demodulator and its parts.
//!
//! * [`window`]: window functions (rectangular, Hann, Hamming, Blackman, Blackman-Harris,
//!   flat-top, Kaiser), periodic forms.
//! * [`bin`]: one window by Goertzel, no allocation (for targets without a heap).
//! * [`frames`]: borrowed multi-channel input of any supported sample type and layout.
//! * `kernels`: the inner loops (Goertzel recursion, table-driven I/Q).
//! * [`detector`] (`alloc`): the streaming [`PhaseDetector`].
pub mod bin;
pub mod frames;
pub(crate) mod kernels;
pub mod window;

#[cfg(feature = "alloc")]
pub(crate) mod checkpoint;
#[cfg(feature = "alloc")]
pub mod detector;

pub use bin::goertzel_bin;
#[cfg(feature = "alloc")]
pub use detector::{Algorithm, DetectorConfig, PhaseDetector, MAX_SAMPLE};
pub use frames::{Channel, Frames, Sample};
pub use window::WindowKind;

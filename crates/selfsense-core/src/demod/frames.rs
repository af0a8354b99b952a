//! Input samples: element types and multi-channel layouts, borrowed without copying.
use crate::error::{CoreError, Result};

/// A sample type the detector accepts: raw ADC codes (`i16`, `u16`) or volts (`f32`, `f64`).
pub trait Sample: Copy + Send + Sync + 'static {
    /// `true` for floating-point types, whose values must be checked for NaN/inf.
    const IS_FLOAT: bool;
    /// The value as `f64` (exact for every supported type).
    fn to_f64(self) -> f64;
    /// The value as `f32` (exact for `i16`/`u16`; rounded otherwise): the `f32` kernels'
    /// input, converted directly (no detour through `f64`, which a single-precision FPU
    /// does in software).
    fn to_f32(self) -> f32;
    /// The samples as `i16` when `Self` is `i16`, the only type the exact integer kernel
    /// takes (`None` otherwise).
    #[inline(always)]
    fn as_i16_slice(_x: &[Self]) -> Option<&[i16]> {
        None
    }
    /// `false` for NaN or infinity.
    fn is_finite(self) -> bool;
}

macro_rules! int_sample {
    ($($t:ty),*) => {$(
        impl Sample for $t {
            const IS_FLOAT: bool = false;
            #[inline(always)]
            fn to_f64(self) -> f64 { self as f64 }
            #[inline(always)]
            fn to_f32(self) -> f32 { self as f32 }
            #[inline(always)]
            fn is_finite(self) -> bool { true }
        }
    )*};
}
int_sample!(u16, i32, u32);

impl Sample for i16 {
    const IS_FLOAT: bool = false;
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        true
    }
    #[inline(always)]
    fn as_i16_slice(x: &[i16]) -> Option<&[i16]> {
        Some(x)
    }
}

impl Sample for f32 {
    const IS_FLOAT: bool = true;
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
}

impl Sample for f64 {
    const IS_FLOAT: bool = true;
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

/// One channel: element `i` is `data[i * stride]`.
#[derive(Debug, Clone, Copy)]
pub struct Channel<'a, S> {
    /// Backing slice, starting at element 0 of the channel.
    pub data: &'a [S],
    /// Distance between consecutive samples, in elements (0 repeats one sample).
    pub stride: usize,
}

/// How the channels of a block of frames are laid out in memory.
#[derive(Debug, Clone, Copy)]
enum Layout<'a, S> {
    /// One buffer: element `(i, c)` is `data[i * frame_stride + c * channel_stride]`
    /// (covers C-ordered `(n, C)` arrays, Fortran order and strided numpy views).
    Strided {
        data: &'a [S],
        frame_stride: usize,
        channel_stride: usize,
    },
    /// One buffer per channel.
    Planar(&'a [Channel<'a, S>]),
}

/// A block of `len` frames of `channels` samples each, borrowed from the caller.
#[derive(Debug, Clone, Copy)]
pub struct Frames<'a, S> {
    layout: Layout<'a, S>,
    /// First frame of the view (so that sub-blocks are O(1) views of any layout).
    start: usize,
    len: usize,
    channels: usize,
}

fn needed(len: usize, stride: usize) -> Option<usize> {
    if len == 0 {
        Some(0)
    } else {
        (len - 1).checked_mul(stride)?.checked_add(1)
    }
}

/// At least one channel.
fn check_channels(channels: usize) -> Result<()> {
    if channels == 0 {
        return Err(CoreError::range(
            "channels",
            0.0,
            "channels >= 1",
            1.0,
            f64::INFINITY,
        ));
    }
    Ok(())
}

impl<'a, S: Sample> Frames<'a, S> {
    /// Frames stored row-major as `(len, channels)`, contiguous: `data.len() == len * channels`.
    pub fn interleaved(data: &'a [S], channels: usize) -> Result<Self> {
        check_channels(channels)?;
        if !data.len().is_multiple_of(channels) {
            return Err(CoreError::Shape {
                name: "x",
                what: "elements (a multiple of channels)",
                expected: (data.len() / channels + 1) * channels,
                got: data.len(),
            });
        }
        Ok(Frames {
            layout: Layout::Strided {
                data,
                frame_stride: channels,
                channel_stride: 1,
            },
            start: 0,
            len: data.len() / channels,
            channels,
        })
    }

    /// Frames in one buffer with arbitrary non-negative strides (in elements).
    pub fn strided(
        data: &'a [S],
        len: usize,
        channels: usize,
        frame_stride: usize,
        channel_stride: usize,
    ) -> Result<Self> {
        check_channels(channels)?;
        let last = if len == 0 {
            Some(0)
        } else {
            (len - 1)
                .checked_mul(frame_stride)
                .and_then(|a| {
                    (channels - 1)
                        .checked_mul(channel_stride)
                        .and_then(|b| a.checked_add(b))
                })
                .and_then(|a| a.checked_add(1))
        };
        match last {
            Some(need) if need <= data.len() || len == 0 => Ok(Frames {
                layout: Layout::Strided {
                    data,
                    frame_stride,
                    channel_stride,
                },
                start: 0,
                len,
                channels,
            }),
            _ => Err(CoreError::Shape {
                name: "x",
                what: "elements for the given strides",
                expected: last.unwrap_or(usize::MAX),
                got: data.len(),
            }),
        }
    }

    /// One buffer per channel, each with its own stride; all hold at least `len` samples.
    pub fn planar(channels: &'a [Channel<'a, S>], len: usize) -> Result<Self> {
        check_channels(channels.len())?;
        for ch in channels {
            match needed(len, ch.stride) {
                Some(need) if need <= ch.data.len() => {}
                _ => {
                    return Err(CoreError::Shape {
                        name: "x",
                        what: "samples in every channel",
                        expected: len,
                        got: ch.data.len() / ch.stride.max(1),
                    })
                }
            }
        }
        Ok(Frames {
            layout: Layout::Planar(channels),
            start: 0,
            len,
            channels: channels.len(),
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Frames `[a, b)` of this block as a block of their own (O(1), no copy); `None` if the
    /// range is not inside the block.
    pub fn slice(&self, a: usize, b: usize) -> Option<Self> {
        (a <= b && b <= self.len).then(|| Frames {
            start: self.start + a,
            len: b - a,
            ..*self
        })
    }

    /// Channel `c` as a strided view starting at frame 0 of the block.
    #[inline]
    pub fn channel(&self, c: usize) -> Channel<'a, S> {
        match self.layout {
            Layout::Strided {
                data,
                frame_stride,
                channel_stride,
            } => {
                let off = self.start * frame_stride + c * channel_stride;
                Channel {
                    data: data.get(off..).unwrap_or(&[]),
                    stride: frame_stride,
                }
            }
            Layout::Planar(chs) => {
                let ch = chs[c];
                Channel {
                    data: ch.data.get(self.start * ch.stride..).unwrap_or(&[]),
                    stride: ch.stride,
                }
            }
        }
    }

    /// The whole block as one contiguous interleaved slice, when it is laid out that way.
    #[inline]
    pub fn as_interleaved(&self) -> Option<&'a [S]> {
        let c = self.channels;
        match self.layout {
            Layout::Strided {
                data,
                frame_stride,
                channel_stride,
            } if (frame_stride == c && (channel_stride == 1 || c == 1))
                || self.len <= 1 && channel_stride == 1 =>
            {
                let from = self.start * frame_stride;
                data.get(from..from + self.len * c)
            }
            Layout::Planar(chs) if c == 1 && chs[0].stride == 1 => {
                chs[0].data.get(self.start..self.start + self.len)
            }
            _ => None,
        }
    }

    /// Index (flat, in frame-major order) of the first sample that is NaN, infinite or
    /// larger in magnitude than `limit`, if any (one comparison per sample: `|v| <= limit`
    /// fails for NaN). Integer samples are never beyond a `limit >= 2^32`.
    pub fn first_beyond(&self, limit: f64) -> Option<usize> {
        if !S::IS_FLOAT {
            return None;
        }
        // |v| <= limit as an integer compare of the magnitude bits (NaN's are above
        // inf's, which are above any finite limit's): as cheap as `is_finite`
        let lim = limit.to_bits();
        let ok = |v: S| v.to_f64().to_bits() & !(1u64 << 63) <= lim;
        if let Some(flat) = self.as_interleaved() {
            return flat.iter().position(|&v| !ok(v));
        }
        let mut first: Option<usize> = None;
        for c in 0..self.channels {
            let ch = self.channel(c);
            if let Some(i) = (0..self.len).position(|i| !ok(ch.data[i * ch.stride])) {
                let flat = i * self.channels + c;
                first = Some(first.map_or(flat, |f| f.min(flat)));
            }
        }
        first
    }

    /// The sample at flat (frame-major) index `i`, as `f64` (`None` past the end).
    pub fn get(&self, i: usize) -> Option<f64> {
        let (frame, c) = (i / self.channels, i % self.channels);
        if frame >= self.len {
            return None;
        }
        let ch = self.channel(c);
        ch.data.get(frame * ch.stride).map(|v| v.to_f64())
    }

    /// Index (flat, in frame-major order) of the first non-finite sample, if any.
    pub fn first_non_finite(&self) -> Option<usize> {
        if !S::IS_FLOAT {
            return None;
        }
        if let Some(flat) = self.as_interleaved() {
            return flat.iter().position(|v| !v.is_finite());
        }
        let mut first: Option<usize> = None;
        for c in 0..self.channels {
            let ch = self.channel(c);
            if let Some(i) = (0..self.len).position(|i| !ch.data[i * ch.stride].is_finite()) {
                let flat = i * self.channels + c;
                first = Some(first.map_or(flat, |f| f.min(flat)));
            }
        }
        first
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interleaved_channel_views() {
        let x = [1i16, 2, 3, 4, 5, 6];
        let fr = Frames::interleaved(&x, 2).unwrap();
        assert_eq!(fr.len(), 3);
        let c1 = fr.channel(1);
        assert_eq!(
            (c1.data[0], c1.data[c1.stride], c1.data[2 * c1.stride]),
            (2, 4, 6)
        );
        assert!(fr.as_interleaved().is_some());
        assert!(Frames::interleaved(&x[..5], 2).is_err());
    }

    #[test]
    fn strided_bounds_are_checked() {
        let x = [0.0f64; 10];
        assert!(Frames::strided(&x, 5, 2, 1, 5).is_ok()); // Fortran order (5, 2)
        assert!(Frames::strided(&x, 6, 2, 1, 5).is_err());
        assert!(Frames::strided(&x, 0, 2, 1, 5).is_ok());
    }

    #[test]
    fn slices_are_views_of_every_layout() {
        let x: [i16; 12] = core::array::from_fn(|i| i as i16);
        let fr = Frames::interleaved(&x, 2).unwrap(); // 6 frames
        let s = fr.slice(2, 5).unwrap();
        assert_eq!(s.len(), 3);
        assert_eq!(s.as_interleaved().unwrap(), &x[4..10]);
        let c1 = s.channel(1);
        assert_eq!((c1.data[0], c1.data[2 * c1.stride]), (5, 9));
        let f = Frames::strided(&x, 6, 2, 1, 6).unwrap(); // Fortran order
        let c1 = f.slice(1, 3).unwrap().channel(1);
        assert_eq!((c1.data[0], c1.data[1]), (7, 8));
        let chans = [
            Channel {
                data: &x[..6],
                stride: 1,
            },
            Channel {
                data: &x[6..],
                stride: 1,
            },
        ];
        let p = Frames::planar(&chans, 6).unwrap().slice(4, 6).unwrap();
        assert_eq!(p.channel(1).data[0], 10);
        assert!(fr.slice(4, 7).is_none() && fr.slice(3, 2).is_none());
    }

    #[test]
    fn non_finite_found_in_any_layout() {
        let mut x = [0.0f64; 10];
        x[7] = f64::NAN;
        let fr = Frames::strided(&x, 5, 2, 1, 5).unwrap(); // element 7 = frame 2, channel 1
        assert_eq!(fr.first_non_finite(), Some(2 * 2 + 1));
        let fr = Frames::interleaved(&x, 2).unwrap();
        assert_eq!(fr.first_non_finite(), Some(7));
    }
}

//! Error messages into a caller's fixed `char` buffer, without allocating.
use core::ffi::c_char;
use core::fmt;

/// A `fmt::Write` into a byte buffer that keeps room for the terminating NUL, cuts the text
/// at a UTF-8 character boundary when it does not fit, and counts the full length.
pub(crate) struct Text<'a> {
    buf: &'a mut [u8],
    len: usize,
    total: usize,
    full: bool,
}

impl<'a> Text<'a> {
    /// A writer into `buf` (may be empty: only the length is counted).
    pub(crate) fn new(buf: &'a mut [u8]) -> Self {
        Text {
            buf,
            len: 0,
            total: 0,
            full: false,
        }
    }

    /// NUL-terminate what was written; the full message's length in bytes (without the
    /// NUL), as `snprintf` counts it.
    pub(crate) fn finish(self) -> usize {
        if let Some(b) = self.buf.get_mut(self.len) {
            *b = 0;
        }
        self.total
    }
}

impl fmt::Write for Text<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.total = self.total.saturating_add(s.len());
        if self.full {
            return Ok(());
        }
        let room = self.buf.len().saturating_sub(1) - self.len;
        let mut take = s.len();
        if take > room {
            take = room;
            while !s.is_char_boundary(take) {
                take -= 1;
            }
            self.full = true;
        }
        self.buf[self.len..self.len + take].copy_from_slice(&s.as_bytes()[..take]);
        self.len += take;
        Ok(())
    }
}

/// Write `msg` (or the empty string) to the C buffer `buf` of `len` bytes, NUL-terminated
/// and cut to fit; returns the full length.
///
/// # Safety
/// `buf` is NULL or valid for writes of `len` bytes.
pub(crate) unsafe fn write_c(
    msg: Option<&dyn fmt::Display>,
    buf: *mut c_char,
    len: usize,
) -> usize {
    let bytes: &mut [u8] = if buf.is_null() || len == 0 {
        &mut []
    } else {
        // SAFETY: the caller's contract: `len` writable bytes at `buf` (u8 and c_char have
        // the same size and alignment)
        unsafe { core::slice::from_raw_parts_mut(buf.cast::<u8>(), len) }
    };
    let mut t = Text::new(bytes);
    if let Some(m) = msg {
        let _ = fmt::write(&mut t, format_args!("{m}"));
    }
    t.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::fmt::Write;

    #[test]
    fn cuts_at_a_character_boundary_and_counts_the_whole() {
        let mut buf = [0xffu8; 6];
        let mut t = Text::new(&mut buf);
        t.write_str("ab±cd").unwrap(); // ± is two bytes: a b ± c fits 5 bytes
        t.write_str("xyz").unwrap();
        assert_eq!(t.finish(), 9);
        assert_eq!(&buf, b"ab\xc2\xb1c\0");
        let mut buf = [0xffu8; 4];
        let mut t = Text::new(&mut buf);
        t.write_str("a±b").unwrap(); // room 3: a ± fits, then b does not
        assert_eq!(t.finish(), 4);
        assert_eq!(&buf, b"a\xc2\xb1\0");
        let mut buf = [0xffu8; 3];
        let mut t = Text::new(&mut buf);
        t.write_str("±±").unwrap(); // room 2: one ±
        t.write_str("z").unwrap(); // nothing after a cut
        assert_eq!(t.finish(), 5);
        assert_eq!(&buf, b"\xc2\xb1\0");
    }

    #[test]
    fn empty_and_one_byte_buffers() {
        let mut t = Text::new(&mut []);
        t.write_str("hello").unwrap();
        assert_eq!(t.finish(), 5);
        let mut one = [7u8; 1];
        let mut t = Text::new(&mut one);
        t.write_str("hello").unwrap();
        assert_eq!(t.finish(), 5);
        assert_eq!(one, [0]);
    }
}

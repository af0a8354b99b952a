//! Per-channel sample statistics and the stuck-channel run.

/// One channel's statistics over a block of samples: extremes, sum, rail count, and the
/// run of whole 4-sample groups within `span` of each other and off the rails.
pub(super) struct Scan {
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) sum: f64,
    pub(super) clip: u64,
    pub(super) rlo: f64,
    pub(super) rhi: f64,
    pub(super) rlen: u64,
    pub(super) stuck: bool,
}

impl Scan {
    /// Add samples `it`; `rails`: the lowest and highest code; a run of `need` samples
    /// within `span` (sample units) sets `stuck`. Four samples at a time: the run (a chain
    /// from sample to sample) steps once per four.
    #[inline]
    pub(super) fn scan<I: Iterator<Item = f64>>(
        &mut self,
        mut it: I,
        rails: (f64, f64),
        span: f64,
        need: u64,
    ) {
        loop {
            let mut b = [0.0f64; 4];
            let mut m = 0;
            while m < 4 {
                match it.next() {
                    Some(v) => {
                        b[m] = v;
                        m += 1;
                    }
                    None => break,
                }
            }
            if m == 0 {
                return;
            }
            // (plain comparisons: branch-free, and the samples are finite)
            let (mut bl, mut bh, mut clip) = (f64::INFINITY, f64::NEG_INFINITY, 0u64);
            for &v in &b[..m] {
                bl = if v < bl { v } else { bl };
                bh = if v > bh { v } else { bh };
                clip += ((v <= rails.0) | (v >= rails.1)) as u64;
            }
            self.sum += (b[0] + b[1]) + (b[2] + b[3]);
            self.lo = if bl < self.lo { bl } else { self.lo };
            self.hi = if bh > self.hi { bh } else { self.hi };
            self.clip += clip;
            let (a, c) = (
                if bl < self.rlo { bl } else { self.rlo },
                if bh > self.rhi { bh } else { self.rhi },
            );
            if clip == 0 && c - a <= span {
                (self.rlo, self.rhi, self.rlen) = (a, c, self.rlen + m as u64);
            } else if clip == 0 && bh - bl <= span {
                (self.rlo, self.rhi, self.rlen) = (bl, bh, m as u64);
            } else {
                (self.rlo, self.rhi, self.rlen) = (f64::INFINITY, f64::NEG_INFINITY, 0);
            }
            self.stuck |= self.rlen >= need;
            if m < 4 {
                return;
            }
        }
    }
}

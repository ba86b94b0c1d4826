//! A fixed-size latency histogram: records in O(1) without allocation, answers percentiles once
//! per statistics interval. Resolution 100 ns up to 100 us, 10 us up to 10 ms, 1 ms up to 1 s;
//! the maximum is kept exactly.

use shieldpose_shm_types::TimingSummary;

const FINE: usize = 1000; // 0..100 us, 100 ns wide
const MID: usize = 990; // 100 us..10 ms, 10 us wide
const COARSE: usize = 990; // 10 ms..1 s, 1 ms wide
const BUCKETS: usize = FINE + MID + COARSE + 1;

/// Durations in nanoseconds.
#[derive(Clone)]
pub struct Histogram {
    counts: Box<[u32; BUCKETS]>,
    samples: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    /// An empty histogram (its one allocation happens here).
    pub fn new() -> Self {
        Histogram { counts: Box::new([0; BUCKETS]), samples: 0, max_ns: 0 }
    }

    fn bucket(ns: u64) -> usize {
        if ns < 100_000 {
            (ns / 100) as usize
        } else if ns < 10_000_000 {
            FINE + ((ns - 100_000) / 10_000) as usize
        } else if ns < 1_000_000_000 {
            FINE + MID + ((ns - 10_000_000) / 1_000_000) as usize
        } else {
            BUCKETS - 1
        }
    }

    /// Upper edge of a bucket (the value reported for a percentile falling in it).
    fn upper(b: usize) -> u64 {
        if b < FINE {
            (b as u64 + 1) * 100
        } else if b < FINE + MID {
            100_000 + (b - FINE) as u64 * 10_000 + 10_000
        } else if b < BUCKETS - 1 {
            10_000_000 + (b - FINE - MID) as u64 * 1_000_000 + 1_000_000
        } else {
            u64::MAX
        }
    }

    /// Records one duration.
    pub fn record(&mut self, ns: u64) {
        self.counts[Self::bucket(ns)] += 1;
        self.samples += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Number of recorded durations.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The `q`-quantile (0..=1), as the upper edge of its bucket, capped at the maximum.
    pub fn quantile(&self, q: f64) -> u64 {
        if self.samples == 0 {
            return 0;
        }
        let rank = ((self.samples as f64 * q).ceil() as u64).clamp(1, self.samples);
        let mut seen = 0u64;
        for (b, &c) in self.counts.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                return Self::upper(b).min(self.max_ns);
            }
        }
        self.max_ns
    }

    /// p50 / p99 / max of what was recorded.
    pub fn summary(&self) -> TimingSummary {
        TimingSummary {
            samples: self.samples,
            p50_ns: self.quantile(0.5),
            p99_ns: self.quantile(0.99),
            max_ns: self.max_ns,
        }
    }

    /// Forgets everything (start of a new interval).
    pub fn clear(&mut self) {
        self.counts.fill(0);
        self.samples = 0;
        self.max_ns = 0;
    }

    /// Adds another histogram's counts (whole-run totals from intervals).
    pub fn merge(&mut self, other: &Histogram) {
        for (a, b) in self.counts.iter_mut().zip(other.counts.iter()) {
            *a += *b;
        }
        self.samples += other.samples;
        self.max_ns = self.max_ns.max(other.max_ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles() {
        let mut h = Histogram::new();
        for k in 1..=1000u64 {
            h.record(k * 1000); // 1 us .. 1 ms
        }
        let s = h.summary();
        assert_eq!(s.samples, 1000);
        assert_eq!(s.max_ns, 1_000_000);
        assert!((490_000..=510_000).contains(&s.p50_ns), "{s:?}");
        assert!((980_000..=1_000_000).contains(&s.p99_ns), "{s:?}");
        h.clear();
        assert_eq!(h.summary().p99_ns, 0);
        h.record(5_000_000_000);
        assert_eq!(h.summary().p50_ns, 5_000_000_000);
    }
}

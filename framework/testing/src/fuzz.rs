//! What the bounded fuzz loops of the ordinary test run share: a small deterministic
//! generator (the cases are the same every run) and their case count.

/// Xorshift64 (Marsaglia 2003): cheap, seeded, the same sequence on every machine.
pub struct Xorshift(u64);

impl Xorshift {
    /// A generator from a seed (0 is taken as 1: xorshift never leaves 0).
    pub fn new(seed: u64) -> Self {
        Xorshift(seed.max(1))
    }

    /// The next value.
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// A value in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A fuzz loop's case count: `default`, or `SUPPLE_FUZZ_ITERATIONS / cost` for a longer
/// soak (`cost`: how many of the cheapest loop's cases one case of this loop is worth).
pub fn fuzz_cases(default: usize, cost: usize) -> usize {
    std::env::var("SUPPLE_FUZZ_ITERATIONS").ok().and_then(|v| v.parse::<usize>().ok()).map_or(default, |n| n / cost.max(1))
}

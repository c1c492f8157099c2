//! A small deterministic generator for tests: Knuth's MMIX linear congruential generator,
//! $x \leftarrow 6364136223846793005\,x + 1442695040888963407 \bmod 2^{64}$, the same sequence
//! on every platform. Two ways to read it, as the tests that use it always have: the high
//! 31 bits of the state ([`Lcg::bits31`] and what is built on it), or its high 53 bits as a
//! double in [0, 1) ([`Lcg::next_f64`] and what is built on that).

/// The generator; its state is the seed.
pub struct Lcg(pub u64);

impl Lcg {
    fn step(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        self.0
    }

    /// The high 31 bits of the next state.
    pub fn bits31(&mut self) -> u64 {
        self.step() >> 33
    }

    /// An integer in [0, n): [`Lcg::bits31`] modulo n.
    pub fn below(&mut self, n: usize) -> usize {
        (self.bits31() % n as u64) as usize
    }

    /// Uniform in [0, 1) from [`Lcg::bits31`] (31 bits).
    pub fn unit(&mut self) -> f64 {
        self.bits31() as f64 / (1u64 << 31) as f64
    }

    /// Uniform in [lo, hi) from [`Lcg::unit`].
    pub fn f64_in(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// A coefficient with two decimals, of magnitude in [lo, hi] and a random sign, from
    /// [`Lcg::unit`].
    pub fn coef(&mut self, lo: f64, hi: f64) -> f64 {
        let mag = ((lo + (hi - lo) * self.unit()) * 100.0).round() / 100.0;
        if self.unit() < 0.5 {
            -mag
        } else {
            mag
        }
    }

    /// An element of `v`, by [`Lcg::below`].
    pub fn pick<T: Clone>(&mut self, v: &[T]) -> T {
        v[self.below(v.len())].clone()
    }

    /// Uniform in [0, 1) from the high 53 bits of the next state.
    pub fn next_f64(&mut self) -> f64 {
        (self.step() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi) from [`Lcg::next_f64`].
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// An integer in [0, n) from [`Lcg::next_f64`], scaled.
    pub fn index(&mut self, n: usize) -> usize {
        ((self.next_f64() * n as f64) as usize).min(n - 1)
    }

    /// A factor in [0.5, 2], log-uniform, from [`Lcg::next_f64`].
    pub fn factor(&mut self) -> f64 {
        2f64.powf(2.0 * self.next_f64() - 1.0)
    }

    /// Uniform in [-1, 1], from [`Lcg::next_f64`].
    pub fn sym(&mut self) -> f64 {
        2.0 * self.next_f64() - 1.0
    }

    /// A magnitude in [0.5, 1.5] with a random sign: bounded away from zero.
    pub fn nonzero(&mut self) -> f64 {
        let m = 0.5 + self.next_f64();
        if self.next_f64() < 0.5 {
            -m
        } else {
            m
        }
    }
}

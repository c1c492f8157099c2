// The sample window of generated observers: the last `kernel::WINDOW` samples, channel by
// channel, and the sample clock. Emitted into every generated module after the kernel; it
// needs `Real`, `NY`, `NU`, `NR`, `USED_Y`, `USED_SIGNALS` and `kernel` in scope.

/// The last [`kernel::WINDOW`] samples, channel by channel, with their times.
///
/// Time is kept as $t = t_b + j\,\Delta t$ (the base is moved whenever Δt changes), not by
/// adding Δt at each sample, so that it does not drift by accumulated round-off.
#[derive(Debug, Clone, Copy)]
pub struct Window {
    n: usize,
    t: [Real; kernel::WINDOW],
    y: [[Real; kernel::WINDOW]; NY],
    u: [[Real; kernel::WINDOW]; NU],
    rho: [[Real; kernel::WINDOW]; NR],
    base: Real,
    dt: Real,
    count: u64,
}

/// The interpolation of every channel on one interval.
#[derive(Debug, Clone, Copy)]
pub struct Pieces {
    y: [kernel::Piece; NY],
    rho: [kernel::Piece; NR],
    basis: kernel::Basis,
}

impl Pieces {
    /// The differences τ − t_j, shared by every channel at one τ.
    #[inline]
    pub fn nodes(&self, tau: Real) -> kernel::Nodes {
        self.basis.nodes(tau)
    }
}

impl Window {
    /// A window holding the first sample at time `t0`.
    pub fn new(t0: Real, y: &[Real; NY], u: &[Real; NU], signals: &[Real; NR]) -> Window {
        let mut w = Window {
            n: 0,
            t: [0.0; kernel::WINDOW],
            y: [[0.0; kernel::WINDOW]; NY],
            u: [[0.0; kernel::WINDOW]; NU],
            rho: [[0.0; kernel::WINDOW]; NR],
            base: t0,
            dt: Real::NAN,
            count: 0,
        };
        w.put(t0, y, u, signals);
        w
    }

    fn put(&mut self, t: Real, y: &[Real; NY], u: &[Real; NU], signals: &[Real; NR]) {
        let j = self.n;
        self.t[j] = t;
        for c in 0..NY {
            self.y[c][j] = y[c];
        }
        for c in 0..NU {
            self.u[c][j] = u[c];
        }
        for c in 0..NR {
            self.rho[c][j] = signals[c];
        }
        self.n += 1;
    }

    /// Append the sample `dt` after the last one (the window must not be full).
    pub fn push(&mut self, y: &[Real; NY], u: &[Real; NU], signals: &[Real; NR], dt: Real) {
        if dt != self.dt {
            self.base = self.t[self.n - 1];
            self.dt = dt;
            self.count = 0;
        }
        self.count += 1;
        let t = self.base + self.count as Real * dt;
        self.put(t, y, u, signals);
    }

    /// Drop the oldest sample if the window is full.
    pub fn settle(&mut self) {
        if self.n < kernel::WINDOW {
            return;
        }
        self.t.copy_within(1.., 0);
        for c in 0..NY {
            self.y[c].copy_within(1.., 0);
        }
        for c in 0..NU {
            self.u[c].copy_within(1.., 0);
        }
        for c in 0..NR {
            self.rho[c].copy_within(1.., 0);
        }
        self.n -= 1;
    }

    /// Number of samples held.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether no sample is held (never, after [`Window::new`]).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The time of the newest sample.
    pub fn time(&self) -> Real {
        self.t[self.n - 1]
    }

    /// The interpolation of every channel on interval `i`.
    pub fn pieces(&self, i: usize) -> Pieces {
        let ts = &self.t[..self.n];
        let mut p = Pieces {
            y: [kernel::Piece::Poly { start: 0, len: 0 }; NY],
            rho: [kernel::Piece::Poly { start: 0, len: 0 }; NR],
            basis: kernel::Basis::new(ts, i),
        };
        for c in 0..NY {
            if USED_Y[c] {
                p.y[c] = kernel::piece(ts, &self.y[c][..self.n], i);
            }
        }
        for c in 0..NR {
            if USED_SIGNALS[c] {
                p.rho[c] = kernel::piece(ts, &self.rho[c][..self.n], i);
            }
        }
        p
    }

    /// Output `c` at `tau` (with its nodes `x`) by its piece.
    #[inline]
    pub fn y_at(&self, p: &Pieces, x: &kernel::Nodes, c: usize, tau: Real) -> Real {
        p.basis.value(p.y[c], x, tau, &self.y[c][..self.n])
    }

    /// Signal `c` at `tau` (with its nodes `x`) by its piece.
    #[inline]
    pub fn rho_at(&self, p: &Pieces, x: &kernel::Nodes, c: usize, tau: Real) -> Real {
        p.basis.value(p.rho[c], x, tau, &self.rho[c][..self.n])
    }

    /// Time of sample `j`.
    #[inline]
    pub fn t(&self, j: usize) -> Real {
        self.t[j]
    }

    /// Output `c` at sample `j`.
    #[inline]
    pub fn y(&self, c: usize, j: usize) -> Real {
        self.y[c][j]
    }

    /// Input `c` at sample `j`.
    #[inline]
    pub fn u(&self, c: usize, j: usize) -> Real {
        self.u[c][j]
    }

    /// Signal `c` at sample `j`.
    #[inline]
    pub fn rho(&self, c: usize, j: usize) -> Real {
        self.rho[c][j]
    }
}

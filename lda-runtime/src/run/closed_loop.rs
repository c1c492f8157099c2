//! The closed loop of a run — plant, sensors, controller — as a producer of samples.
//!
//! Nothing in it depends on the observers, so [`crate::run::simulate`] runs it on its own thread
//! and the observers on another, the two overlapping on two cores; the samples pass between
//! them in chunks ([`CHUNK`] samples each), in order, so the run is the same sample for
//! sample as one thread would make it. Each sample is one row of `f64`s ([`Row`]): t, the
//! plant's states, the measured outputs, the signals, the controller's u, the plant's
//! inputs, the model's states and the true fault sizes.

use crate::run::rig::Rig;
use crate::sim::control::{Controller, PlantSummary};
use crate::sim::sensors::Sensors;
use std::sync::mpsc::SyncSender;

/// Samples per chunk.
pub const CHUNK: usize = 512;

/// Where each part of a sample lies in its row.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    n: usize,
    p: usize,
    r: usize,
    m: usize,
    mp: usize,
    nm: usize,
    nf: usize,
}

/// One sample, unpacked.
pub struct SampleRow<'a> {
    /// t (s).
    pub t: f64,
    /// The plant's states.
    pub x: &'a [f64],
    /// The measured outputs (model order).
    pub y: &'a [f64],
    /// The model's signals.
    pub rho: &'a [f64],
    /// The controller's u (model order).
    pub u: &'a [f64],
    /// The plant's inputs.
    pub up: &'a [f64],
    /// The model's states (from the plant's).
    pub xm: &'a [f64],
    /// The true fault sizes (model order).
    pub sizes: &'a [f64],
}

impl Row {
    /// The row of these sizes: plant states, outputs, signals, model inputs, plant inputs,
    /// model states, faults.
    pub fn new(n: usize, p: usize, r: usize, m: usize, mp: usize, nm: usize, nf: usize) -> Row {
        Row {
            n,
            p,
            r,
            m,
            mp,
            nm,
            nf,
        }
    }

    /// Entries per row.
    pub fn width(&self) -> usize {
        1 + self.n + self.p + self.r + self.m + self.mp + self.nm + self.nf
    }

    /// Split `row` into its parts.
    pub fn unpack<'a>(&self, row: &'a [f64]) -> SampleRow<'a> {
        let (t, rest) = row.split_at(1);
        let (x, rest) = rest.split_at(self.n);
        let (y, rest) = rest.split_at(self.p);
        let (rho, rest) = rest.split_at(self.r);
        let (u, rest) = rest.split_at(self.m);
        let (up, rest) = rest.split_at(self.mp);
        let (xm, sizes) = rest.split_at(self.nm);
        SampleRow {
            t: t[0],
            x,
            y,
            rho,
            u,
            up,
            xm,
            sizes: &sizes[..self.nf],
        }
    }
}

/// An impulse on what the controller reads: `size` added to output `output` at every
/// `every`-th sample from `first` (the closed loop's response to a sensor's error, by
/// finite differences against the run without it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kick {
    /// The output (model order).
    pub output: usize,
    /// The impulse.
    pub size: f64,
    /// The first sample kicked.
    pub first: usize,
    /// Samples between kicks (≥ 1).
    pub every: usize,
}

/// Plant, sensors and controller, and the state between samples.
pub struct ClosedLoop {
    /// An impulse on what the controller reads, if any.
    pub kick: Option<Kick>,
    /// The plant and its wiring.
    pub rig: Rig,
    /// The controller.
    pub controller: Box<dyn Controller + Send>,
    /// The sensors.
    pub sensors: Sensors,
    /// The true outputs, where the controller reads them (else empty).
    pub true_outputs: Vec<f64>,
    /// Peaks of the plant's states and inputs.
    pub peaks: PlantSummary,
    /// Sample interval (s).
    pub dt: f64,
    /// Plant RK4 steps per sample interval.
    pub sub: usize,
    /// The last sample's index.
    pub samples: usize,
    /// The plant's state.
    pub x: Vec<f64>,
    /// The model's state (from the plant's).
    pub xm: Vec<f64>,
    /// The layout of a sample.
    pub row: Row,
}

impl ClosedLoop {
    /// Make sample `k` into `out` (one row), then integrate the plant to the next sample.
    /// False if a value of the row is not finite (the run ends there).
    fn sample(&mut self, k: usize, out: &mut [f64]) -> bool {
        let t = k as f64 * self.dt;
        let r = self.row;
        out[0] = t;
        let (x, rest) = out[1..].split_at_mut(r.n);
        let (y, rest) = rest.split_at_mut(r.p);
        let (rho, rest) = rest.split_at_mut(r.r);
        let (u, rest) = rest.split_at_mut(r.m);
        let (up, rest) = rest.split_at_mut(r.mp);
        let (xm, sizes) = rest.split_at_mut(r.nm);
        x.copy_from_slice(&self.x);
        self.rig.outputs(t, &self.x, y);
        let truth = !self.true_outputs.is_empty();
        if truth {
            self.true_outputs.copy_from_slice(y);
        }
        self.sensors.measure(y);
        self.rig.signals(t, rho);
        let kicked = self
            .kick
            .filter(|c| k >= c.first && (k - c.first).is_multiple_of(c.every.max(1)));
        let read = if truth { &self.true_outputs[..] } else { &*y };
        match kicked {
            Some(c) => {
                let mut v = read.to_vec();
                if let Some(r) = v.get_mut(c.output) {
                    *r += c.size;
                }
                self.controller.control(t, &v, rho, u);
            }
            None => self.controller.control(t, read, rho, u),
        }
        self.rig.plant_inputs(u, up);
        if self.rig.is_identity() {
            xm.copy_from_slice(&self.x);
        } else {
            self.rig.model_states(&self.x, &mut self.xm);
            xm.copy_from_slice(&self.xm);
        }
        self.controller.observe(t, xm, u);
        self.peaks.observe(&self.x, up);
        self.rig.fault_sizes(t, sizes);
        if k < self.samples {
            let h = self.dt / self.sub as f64;
            for i in 0..self.sub {
                self.rig
                    .plant
                    .rk4_step(t + i as f64 * h, &mut self.x, up, h);
            }
        }
        out.iter().all(|v| v.is_finite())
    }

    /// The model's states at every sample, to the end or the first sample not finite.
    pub fn model_path(mut self) -> Vec<Vec<f64>> {
        let mut row = vec![0.0; self.row.width()];
        let mut out = Vec::with_capacity(self.samples + 1);
        for k in 0..=self.samples {
            let finite = self.sample(k, &mut row);
            out.push(self.row.unpack(&row).xm.to_vec());
            if !finite {
                break;
            }
        }
        out
    }

    /// Make every sample, in chunks sent to `to`; stops early at a sample that is not
    /// finite, or when the receiver is gone. Gives itself back for its summary.
    pub fn run(mut self, to: SyncSender<Vec<f64>>) -> ClosedLoop {
        let len = self.row.width();
        let mut k = 0;
        while k <= self.samples {
            let rows = CHUNK.min(self.samples + 1 - k);
            let mut chunk = vec![0.0; rows * len];
            let mut finite = true;
            let mut made = 0;
            for row in chunk.chunks_exact_mut(len) {
                finite = self.sample(k, row);
                k += 1;
                made += 1;
                if !finite {
                    break;
                }
            }
            chunk.truncate(made * len);
            if to.send(chunk).is_err() || !finite {
                break;
            }
        }
        self
    }
}

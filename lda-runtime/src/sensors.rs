//! Sampled sensors: y_meas = Q(y + bias + noise), per output, at the sample rate.
//!
//! Noise is Gaussian with the given standard deviation (Box–Muller on a seeded generator,
//! so runs repeat exactly); Q rounds to a multiple of the quantum (0 = none). All zero in the
//! paper's scenarios.

use crate::scenario::Sensor;

/// The sensors of all outputs.
#[derive(Debug, Clone)]
pub struct Sensors {
    each: Vec<Sensor>,
    state: u64,
}

impl Sensors {
    /// One sensor per output (ideal where none is given) and a seed.
    pub fn new(each: Vec<Sensor>, seed: u64) -> Sensors {
        Sensors {
            each,
            state: seed ^ 0x9e37_79b9_7f4a_7c15,
        }
    }

    /// Whether every sensor is ideal.
    pub fn ideal(&self) -> bool {
        self.each
            .iter()
            .all(|s| s.noise == 0.0 && s.bias == 0.0 && s.quantum == 0.0)
    }

    /// Measure `y` in place.
    pub fn measure(&mut self, y: &mut [f64]) {
        for i in 0..y.len().min(self.each.len()) {
            let s = self.each[i];
            let noise = if s.noise > 0.0 {
                s.noise * self.gaussian()
            } else {
                0.0
            };
            let v = y[i] + s.bias + noise;
            y[i] = if s.quantum > 0.0 {
                (v / s.quantum).round() * s.quantum
            } else {
                v
            };
        }
    }

    fn uniform(&mut self) -> f64 {
        self.state = self
            .state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((self.state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn gaussian(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bias_quantum_and_noise_statistics() {
        let s = |noise, bias, quantum| Sensor {
            noise,
            bias,
            quantum,
        };
        let mut q = Sensors::new(vec![s(0.0, 0.5, 0.25)], 1);
        let mut y = [1.1];
        q.measure(&mut y);
        assert_eq!(y[0], 1.5); // 1.6 rounded to a multiple of 0.25
        let mut n = Sensors::new(vec![s(2.0, 0.0, 0.0)], 7);
        let xs: Vec<f64> = (0..20000)
            .map(|_| {
                let mut y = [0.0];
                n.measure(&mut y);
                y[0]
            })
            .collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
        // 20000 samples: the standard error of the mean is 2/√20000 ≈ 0.014.
        assert!(mean.abs() < 0.06 && (sd - 2.0).abs() < 0.06, "{mean} {sd}");
    }
}

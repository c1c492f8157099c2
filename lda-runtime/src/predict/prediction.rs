//! What a sensor spec will do to each estimate, from the linear analysis of
//! [`lda_synth::diagnose::robustness`]: at one point, and along a scenario's trajectory.
//!
//! Imperfections of different outputs are independent and add in the mean square. Per
//! output j with noise σ_j, quantisation step q_j, bias b_j, bias random walk σ_d,j (per √s)
//! and a delay of n_j samples:
//! $$\sigma_{\mathrm{eff}}^2 = \sigma_j^2 + q_j^2/12, \qquad e_{\mathrm{offset}} = g_j\,b_j, \qquad e_{\mathrm{drift}}(t) = \rho_j\,b_j\,t,$$
//! with g_j the offset gain or ρ_j the drift rate of a unit bias, and the noise's stationary
//! RMS or random walk per unit σ. A drifting bias b(t) (variance σ_d² t) gives
//! $g_j^2\sigma_d^2 t$ through an offset path and $\rho_j^2\sigma_d^2 t^3/3$ through an integrator.
//!
//! **A delay** of n_j samples, τ = n_j Δt, measures $y(t - \tau)$. To first order in τ
//! (Taylor, $y(t-\tau) = y(t) - \tau\,\dot y(t) + \tfrac12\tau^2\ddot y(\xi)$) that is the
//! true output plus the error $\delta y = -\tau\,\dot y$: a bias proportional to the signal's
//! rate. With ẏ frozen at the point it is a constant bias $b_\tau = -n_j\Delta t\,\dot y_j$, so
//! it moves the estimate by $g_j b_\tau$ (offset path) or drifts it at $\rho_j b_\tau$ (an
//! open-loop row), which is n_j times the analysis's `delay_per_sample`; along a trajectory
//! ẏ(t) changes and the same holds sample by sample. It is exact as long as τ is short
//! against the observer's poles and the signal (the neglected term is $\tau^2\ddot y/2$).
//!
//! **Along a trajectory** quantisation is counted by its spectrum ([`super::quantise`]: an
//! encoder moving less than a few steps per sample makes a sawtooth, not white noise), and
//! where the scenario's controller reads the measured outputs, the closed loop's first-order
//! spread of the regressor ψ and of the excitation ([`super::closed`]): E[1/ψ²] to second
//! order and the samples the guard then holds.
//!
//! What this linear analysis cannot predict is said ([`Predicted::unpredicted`]), not
//! dropped: a `saturation` or a converter's `range` clips the output, which is not linear;
//! the prediction holds while the output stays within its limits.
//!
//! Sums of squares are taken as [`f64::hypot`] chains, so that a large (validated) value
//! cannot overflow a square into ∞ or NaN.

use super::{closed, quantise};
use crate::sim::sensors::Sensor;
use indexmap::IndexMap;
use lda_synth::diagnose::robustness::{Bias, FaultRobustness, Noise};
use serde::Serialize;

/// The predicted error of one fault's size estimate (in the size's unit).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Predicted {
    /// The constant part: Σ offset gain × (bias + delay's bias −n·Δt·ẏ).
    pub offset: f64,
    /// The drift: Σ rate × (bias + delay's bias), per second.
    pub drift_rate: f64,
    /// The RMS of noise and quantisation, over the horizon.
    pub noise_rms: f64,
    /// The RMS of the bias random walks over the horizon.
    pub bias_walk_rms: f64,
    /// All of it over `[0, horizon]`: √(offset² + drift²·T²/3 + noise² + walk²).
    pub rms: f64,
    /// Horizon (s).
    pub horizon_s: f64,
    /// The spec's fields the linear analysis does not count, as `output.field`
    /// (`saturation`, the limits of a `range`): the prediction assumes them inactive.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub unpredicted: Vec<String>,
}

/// σ of a sensor's white noise and quantisation together, √(σ² + q²/12) without squaring.
pub fn effective_noise(s: &Sensor) -> f64 {
    s.noise.hypot(s.step() / 12f64.sqrt())
}

/// The fields of `s` (output `y`) a linear analysis cannot count.
fn unpredicted(y: &str, s: &Sensor) -> Vec<String> {
    let mut out = Vec::new();
    if s.saturation.is_some() {
        out.push(format!("{y}.saturation"));
    }
    if s.range.is_some() {
        out.push(format!("{y}.range (its limits; its quantum is counted)"));
    }
    out
}

/// The prediction for one fault at one point, for `sensors` by output name (outputs
/// without an entry are ideal), over `horizon_s` seconds: bias, drift, noise, quantisation
/// (`quantum` or `bits` over `range`) and delay counted, limits named in `unpredicted`.
pub fn at_point(
    f: &FaultRobustness,
    sensors: &IndexMap<String, Sensor>,
    horizon_s: f64,
) -> Predicted {
    let t = horizon_s;
    let (mut offset, mut drift_rate, mut noise, mut walk) = (0.0, 0.0, 0.0f64, 0.0f64);
    let mut unbounded = false;
    let mut not_counted = Vec::new();
    for (y, e) in &f.outputs {
        let Some(s) = sensors.get(y) else { continue };
        not_counted.extend(unpredicted(y, s));
        let sigma = effective_noise(s);
        let delay = s.delay as f64;
        match &e.bias {
            Bias::Offset { gain } => {
                offset += gain * s.bias;
                // b(t) ~ σ_d √t: mean square over [0, T] of g² σ_d² t is g² σ_d² T/2.
                walk = walk.hypot(gain * s.drift * (t / 2.0).sqrt());
            }
            Bias::Drift { rate, .. } => {
                drift_rate += rate * s.bias;
                walk = walk.hypot(rate * s.drift * (t.powi(3) / 12.0).sqrt());
            }
            Bias::Unbounded => unbounded |= s.bias != 0.0 || s.drift != 0.0,
        }
        // n samples of delay: n times the bias −Δt·ẏ of one (first order, module docs).
        match &e.delay_per_sample {
            Bias::Offset { gain } => offset += gain * delay,
            Bias::Drift { rate, .. } => drift_rate += rate * delay,
            Bias::Unbounded => unbounded |= s.delay > 0,
        }
        match e.noise {
            Noise::Unbounded if sigma > 0.0 => unbounded = true,
            _ if sigma > 0.0 => noise = noise.hypot(e.noise.rms_over(t) * sigma),
            _ => {}
        }
    }
    let drift = drift_rate * t / 3f64.sqrt();
    let rms = if unbounded {
        f64::INFINITY
    } else {
        offset.hypot(drift).hypot(noise).hypot(walk)
    };
    Predicted {
        offset,
        drift_rate,
        noise_rms: noise,
        bias_walk_rms: walk,
        rms,
        horizon_s: t,
        unpredicted: not_counted,
    }
}

/// A sensor spec file: any JSON object with a `sensors` map from output names to
/// [`Sensor`]s, e.g. `models/sensors/servo-realistic.json` or a scenario file.
#[derive(Debug, Clone, serde::Deserialize)]
struct SpecFile {
    sensors: IndexMap<String, Sensor>,
    /// A scenario's sample rate (Hz), which the analysis then takes.
    #[serde(default)]
    sample_rate: Option<f64>,
}

/// Read and validate a sensor spec (`-`: standard input); errors name the file and the JSON
/// path, e.g. `$.sensors.I.noise`.
///
/// # Errors
/// The file cannot be read, is not such an object, or a sensor is invalid.
pub fn read_sensors(
    path: &std::path::Path,
) -> Result<IndexMap<String, Sensor>, lda_synth::input::error::InputError> {
    Ok(read_sensor_spec(path)?.0)
}

/// As [`read_sensors`], with the file's `sample_rate` where it has one (a scenario file),
/// finite and > 0.
///
/// # Errors
/// As [`read_sensors`], and a `sample_rate` that is not a finite number > 0.
pub fn read_sensor_spec(
    path: &std::path::Path,
) -> Result<(IndexMap<String, Sensor>, Option<f64>), lda_synth::input::error::InputError> {
    use lda_synth::input::error::{InputError, InputErrorKind};
    let spec: SpecFile =
        lda_synth::input::read_json_with(path, lda_synth::input::InputLimits::default())?;
    let file = lda_synth::input::display_name(path);
    if let Some(r) = spec.sample_rate.filter(|r| !(r.is_finite() && *r > 0.0)) {
        let m = format!(
            "must be a finite number > 0, got {}",
            lda_synth::input::number::Num(r)
        );
        return Err(InputError::at(
            &file,
            "$.sample_rate",
            InputErrorKind::Invalid(m),
        ));
    }
    for (n, s) in &spec.sensors {
        s.validate().map_err(|(f, m)| {
            InputError::at(
                &file,
                format!("$.sensors.{n}.{f}"),
                InputErrorKind::Invalid(m),
            )
        })?;
    }
    Ok((spec.sensors, spec.sample_rate))
}

/// One output's linear responses at one point of a trajectory, in d̂ units.
#[derive(Debug, Clone)]
struct ChannelAt {
    bias: Bias,
    noise: Noise,
    y_dot: f64,
}

/// One stored sample of the ideal run, for one observer.
#[derive(Debug, Clone)]
struct PointAt {
    t: f64,
    psi: f64,
    /// Active, excited and away from transitions: what `rms_error` counts.
    counted: bool,
    /// This fault inactive.
    fault_free: bool,
    /// The ideal run's size error and d̂.
    ideal_error: f64,
    ideal_dhat: f64,
    /// |excitation| − its threshold, and the excitation's sensitivity to each output.
    margin: f64,
    /// The analysed sample whose linear responses hold here.
    at: usize,
}

/// The linear responses at one analysed sample.
#[derive(Debug, Clone)]
struct Analysed {
    exc_dy: Vec<f64>,
    channels: Vec<ChannelAt>,
    /// Per output, |H|² on [`quantise::grid`] (shared by the samples near the one computed).
    spectra: Spectra,
    /// ψ and the excitation, and their gradients by the model's states, where the closed
    /// loop feeds the sensors' noise to the plant ([`closed`]).
    guard: Option<std::sync::Arc<Guard>>,
}

/// ψ and the excitation at a point and their gradients by the model's states.
type Guard = ((f64, f64), Vec<(f64, f64)>);

/// Above this ratio of ψ's variance (from the closed loop) to ψ², the second-order
/// E[1/ψ²] no longer holds.
const SPREAD_LIMIT: f64 = 0.1;

/// Above this ratio of the closed loop's jitter of a true output to its sensor's own error,
/// the run is no longer near the trajectory the analysis linearises about (second-order
/// terms in the state's excursion rival the first-order ones in the sensor's error).
const JITTER_LIMIT: f64 = 3.0;

/// Per output, |H(e^{jω})|² of the estimate on the grid, where the response is stationary.
type Spectra = std::sync::Arc<Vec<Option<Vec<f64>>>>;

/// At most this many spectra per observer along a run (each is a few hundred small solves).
const SPECTRA: usize = 300;

/// One observer along the run.
#[derive(Debug, Clone)]
struct Along {
    points: Vec<PointAt>,
    analysed: Vec<Analysed>,
}

/// The linear responses of every observer along a scenario's ideal run: what
/// [`Trajectory::predict`] combines with any sensor spec.
#[derive(Debug, Clone)]
pub struct Trajectory {
    outputs: Vec<String>,
    dt: f64,
    /// The ω grid of the spectra.
    grid: Vec<f64>,
    /// The closed loop's covariances, where the controller reads the measured outputs.
    closed: Option<closed::LoopNoise>,
    /// Whether the controller reads the measured outputs (else the true ones).
    reads_measured: bool,
    /// The output matrix C, rows by output.
    c: Vec<Vec<f64>>,

    /// Per fault: how far below its value a noisy excitation dips within the hold
    /// (√(2 ln N) σ for the N samples of `hold_s`).
    dips: IndexMap<String, f64>,
    faults: IndexMap<String, Along>,
}

/// One kept sample: the plant's states, the outputs, the controls, the true sizes, the exact
/// estimates.
struct Kept {
    t: f64,
    x: Vec<f64>,
    y: Vec<f64>,
    u: Vec<f64>,
    truth: Vec<f64>,
    est: Vec<lda_kernel::Estimate<f64>>,
}

/// The samples a [`Trajectory`] keeps of the ideal run.
struct Keep {
    /// Every how many samples one is kept, and every how many kept ones analysed.
    stride: usize,
    every: usize,
    k: usize,
    exact: Vec<(String, usize)>,
    rows: Vec<Kept>,
}

impl crate::run::trace::Recorder for Keep {
    fn start(&mut self, trace: &crate::run::trace::Trace) -> std::io::Result<()> {
        self.exact = trace
            .observers
            .iter()
            .enumerate()
            .filter(|(_, o)| o.variant == crate::observe::observer::Variant::Exact)
            .map(|(i, o)| (o.fault.clone(), i))
            .collect();
        Ok(())
    }

    fn sample(&mut self, s: &crate::run::trace::Sample<'_>) -> std::io::Result<()> {
        if self.k.is_multiple_of(self.stride) {
            let est = self.exact.iter().map(|(_, i)| s.estimates[*i]).collect();
            self.rows.push(Kept {
                t: s.t,
                x: s.x.to_vec(),
                y: s.y.to_vec(),
                u: s.u.to_vec(),
                truth: s.truth.to_vec(),
                est,
            });
        }
        self.k += 1;
        Ok(())
    }

    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// One sample in this many seconds of the run is analysed (the linear responses vary with
/// the trajectory, slowly), at most `POINTS`; every kept one gives the regressor and the guard
/// (which do not: 1/ψ² near a zero of the excitation dominates an RMS).
const SPACING_S: f64 = 0.01;
const POINTS: usize = 3000;
const KEPT: usize = 200_000;
/// At most about this many fault-free samples set a threshold.
const THRESHOLD_POINTS: usize = 10_000;

/// Why a trajectory could not be analysed.
#[derive(Debug, thiserror::Error)]
pub enum PredictionError {
    /// The ideal run failed.
    #[error(transparent)]
    Run(#[from] crate::run::simulate::RunError),
    /// The analysis failed at a point.
    #[error("at t = {} s: {source}", lda_synth::input::number::Num(*t))]
    Analysis {
        /// Time.
        t: f64,
        /// What failed.
        source: lda_synth::diagnose::robustness::RobustnessError,
    },
}

impl Trajectory {
    /// Run `scenario` with ideal sensors (exact observers of `design`) and analyse every
    /// observer at about 3000 of its samples.
    ///
    /// # Errors
    /// The run fails, or an observer cannot be analysed at a sample.
    pub fn of(
        scenario: &crate::run::scenario::Scenario,
        model: &lda_synth::Model,
        design: &lda_synth::Design,
    ) -> Result<Trajectory, PredictionError> {
        let mut ideal = scenario.clone();
        ideal.sensors.clear();
        ideal.detection = None;
        ideal.variants = vec![crate::observe::observer::Variant::Exact];
        let samples = (scenario.duration * scenario.sample_rate) as usize + 1;
        let stride = samples.div_ceil(KEPT).max(1);
        let mut keep = Keep {
            stride,
            every: {
                let by_time = (SPACING_S * scenario.sample_rate) as usize / stride;
                by_time.max(samples / stride / POINTS).max(1)
            },
            k: 0,
            exact: Vec::new(),
            rows: Vec::new(),
        };
        let mut banks = crate::run::simulate::runtime_banks(&ideal, design)?;
        let mut go_on = |_: f64| true;
        let options = crate::run::simulate::RunOptions {
            limits: crate::run::cost::Limits::default(),
            decimate: 1,
            recorder: Some(&mut keep),
            progress: &mut go_on,
        };
        let outcome = crate::run::simulate::run_recorded(&ideal, model, &mut banks, options)?;
        let names = outcome.trace.states.clone();
        let reads_measured =
            ideal.controller_inputs == crate::run::scenario::ControllerInputs::Measured;
        let closed = reads_measured
            .then(|| closed::LoopNoise::of(&ideal, model))
            .flatten();
        let mut traj = analyse(&ideal, model, design, &names, &keep, closed.is_some())?;
        traj.closed = closed;
        traj.reads_measured = reads_measured;
        Ok(traj)
    }

    /// The predicted `rms_error` of every fault (size units) under `sensors`, over the
    /// samples `lda simulate` counts for it.
    pub fn predict(&self, sensors: &IndexMap<String, Sensor>) -> IndexMap<String, f64> {
        self.faults
            .iter()
            .map(|(f, pts)| (f.clone(), self.rms(f, pts, sensors)))
            .collect()
    }

    fn rms(&self, fault: &str, along: &Along, sensors: &IndexMap<String, Sensor>) -> f64 {
        self.rms_spread(fault, along, sensors).0
    }

    /// The predicted RMS, and the share of the counted samples where the closed loop
    /// spreads ψ beyond [`SPREAD_LIMIT`].
    fn rms_spread(
        &self,
        fault: &str,
        along: &Along,
        sensors: &IndexMap<String, Sensor>,
    ) -> (f64, f64) {
        let dip = self.dips.get(fault).copied().unwrap_or(1.0);
        let Some(moments) = self.moments(along, sensors, false) else {
            return (f64::INFINITY, 0.0);
        };
        let (mut sum, mut n, mut wide) = (0.0, 0usize, 0usize);
        for (p, (mean, var)) in along.points.iter().zip(moments) {
            let an = &along.analysed[p.at];
            let (psi_var, exc_var) = self.loop_spread(an, p.t, sensors);
            let exc_sigma = self.excitation_noise(an, sensors).hypot(exc_var.sqrt());
            if p.counted && p.margin > dip * exc_sigma {
                let spread = psi_var / (p.psi * p.psi);
                wide += usize::from(spread > SPREAD_LIMIT);
                let psi2 = p.psi * p.psi;
                let size_var = var / psi2 + self.stationary_var(an, p, sensors);
                let e2 = (mean * mean / psi2 + size_var) * (1.0 + 3.0 * spread);
                sum += e2 + p.ideal_error * p.ideal_error;
                n += 1;
            }
        }
        match n {
            0 => (0.0, 0.0),
            n => ((sum / n as f64).sqrt(), wide as f64 / n as f64),
        }
    }

    /// The size estimate's variance at `p` from the stationary responses (quantisation by
    /// its spectrum, [`quantise`]).
    fn stationary_var(
        &self,
        an: &Analysed,
        p: &PointAt,
        sensors: &IndexMap<String, Sensor>,
    ) -> f64 {
        let mut v = 0.0;
        for (j, c) in an.channels.iter().enumerate() {
            let (Some(s), Noise::Stationary { rms }) = (sensors.get(&self.outputs[j]), &c.noise)
            else {
                continue;
            };
            let table = an.spectra[j].as_deref().map(|t| (&self.grid[..], t));
            v += quantise::variance(rms * rms, table, s.noise, s.step(), c.y_dot, self.dt);
        }
        v / (p.psi * p.psi)
    }

    /// The variances of ψ and of the excitation that the closed loop gives at time `t`
    /// under `sensors` (0 where the controller reads the true outputs).
    fn loop_spread(&self, an: &Analysed, t: f64, sensors: &IndexMap<String, Sensor>) -> (f64, f64) {
        let (Some(cl), Some(g)) = (&self.closed, &an.guard) else {
            return (0.0, 0.0);
        };
        let k = (t / self.dt).round() as usize;
        let (gp, ge): (Vec<f64>, Vec<f64>) = g.1.iter().copied().unzip();
        let (mut vp, mut ve) = (0.0, 0.0);
        for (j, y) in self.outputs.iter().enumerate() {
            let Some(s) = sensors.get(y) else { continue };
            let s2 = effective_noise(s).powi(2);
            vp += s2 * cl.variance(k, j, &gp);
            ve += s2 * cl.variance(k, j, &ge);
        }
        (vp, ve)
    }

    /// Per fault, why its prediction under `sensors` does not hold, where it does not: the
    /// closed loop spreads its regressor too wide on more than 5 % of the counted samples
    /// (the second-order E[1/ψ²] fails), or the response is unbounded.
    pub fn not_predicted(&self, sensors: &IndexMap<String, Sensor>) -> IndexMap<String, String> {
        let mut out = IndexMap::new();
        let jitter = self.loop_jitter(sensors);
        for (f, along) in &self.faults {
            let (rms, wide) = self.rms_spread(f, along, sensors);
            if !rms.is_finite() {
                out.insert(
                    f.clone(),
                    "the linear response is unbounded along the run".into(),
                );
            } else if let Some((y, j, own)) = self.jittered(along, &jitter, sensors) {
                out.insert(
                    f.clone(),
                    format!(
                        "the controller, reading the sensors, makes the true {y} jitter by {} (RMS), {:.0}× its sensor's own error {}: the run leaves the trajectory the analysis is linear about",
                        lda_synth::input::number::Num(sig3(j)),
                        j / own,
                        lda_synth::input::number::Num(sig3(own))
                    ),
                );
            } else if wide > 0.05 {
                out.insert(
                    f.clone(),
                    format!(
                        "the noise the controller feeds the plant spreads the regressor ψ by more than {:.0} % of it on {:.0} % of the samples (beyond the second-order analysis)",
                        100.0 * SPREAD_LIMIT.sqrt(),
                        100.0 * wide
                    ),
                );
            }
        }
        out
    }

    /// Per output, the RMS over the run of the jitter the closed loop gives the true output
    /// under `sensors` (empty where the controller reads the true outputs).
    fn loop_jitter(&self, sensors: &IndexMap<String, Sensor>) -> Vec<f64> {
        let Some(cl) = &self.closed else {
            return Vec::new();
        };
        (0..self.outputs.len())
            .map(|m| {
                let (mut sum, mut n) = (0.0, 0usize);
                for k in (0..cl.samples()).step_by(cl.every().max(1)) {
                    for (j, y) in self.outputs.iter().enumerate() {
                        if let Some(s) = sensors.get(y) {
                            sum += effective_noise(s).powi(2) * cl.variance(k, j, &self.c[m]);
                        }
                    }
                    n += 1;
                }
                (sum / n.max(1) as f64).sqrt()
            })
            .collect()
    }

    /// An output the observer of `along` reads that the closed loop jitters by more than
    /// [`JITTER_LIMIT`] times its sensor's own error: (output, jitter, σ).
    fn jittered(
        &self,
        along: &Along,
        jitter: &[f64],
        sensors: &IndexMap<String, Sensor>,
    ) -> Option<(String, f64, f64)> {
        (0..self.outputs.len()).find_map(|m| {
            let own = sensors.get(&self.outputs[m]).map_or(0.0, effective_noise);
            let read = along.analysed.iter().any(|a| {
                let c = &a.channels[m];
                !matches!(c.noise, Noise::Stationary { rms } if rms == 0.0)
                    || !matches!(c.bias, Bias::Offset { gain } if gain == 0.0)
            });
            let j = jitter.get(m).copied().unwrap_or(0.0);
            (read && own > 0.0 && j > JITTER_LIMIT * own).then(|| (self.outputs[m].clone(), j, own))
        })
    }

    /// What this prediction leaves out under `sensors`, in words.
    pub fn left_out(&self, sensors: &IndexMap<String, Sensor>) -> Vec<String> {
        let mut out = Vec::new();
        let noisy = self
            .outputs
            .iter()
            .any(|y| sensors.get(y).is_some_and(|s| effective_noise(s) > 0.0));
        match (self.reads_measured && noisy, self.closed.is_some()) {
            (true, true) => out.push(
                "the noise the controller feeds the plant beyond its first-order spread of ψ and the excitation".into(),
            ),
            (true, false) => out.push(
                "the noise the controller feeds the plant (its closed loop could not be linearised)".into(),
            ),
            _ => {}
        }
        let limits: Vec<String> = self
            .outputs
            .iter()
            .filter_map(|y| sensors.get(y).map(|s| unpredicted(y, s)))
            .flatten()
            .collect();
        if !limits.is_empty() {
            out.push(format!("{} (assumed inside its limits)", limits.join(", ")));
        }
        out
    }

    /// The predicted error of `fault`'s additive estimate d̂ at every kept sample of the run
    /// under `sensors`: (t, mean, σ), the mean from the biases (offsets and integrated
    /// drifts), σ from the noise; `None` for an unknown fault or an unbounded response.
    pub fn additive_error(
        &self,
        fault: &str,
        sensors: &IndexMap<String, Sensor>,
    ) -> Option<Vec<(f64, f64, f64)>> {
        let along = self.faults.get(fault)?;
        let m = self.moments(along, sensors, true)?;
        Some(
            along
                .points
                .iter()
                .zip(m)
                .map(|(p, (mean, var))| (p.t, mean, var.sqrt()))
                .collect(),
        )
    }

    /// The mean and variance of the d̂ error at every point, integrating the drifts and
    /// random walks from t = 0.
    fn moments(
        &self,
        along: &Along,
        sensors: &IndexMap<String, Sensor>,
        stationary: bool,
    ) -> Option<Vec<(f64, f64)>> {
        let mut drift = vec![0.0; self.outputs.len()];
        let mut walk = vec![0.0; self.outputs.len()];
        let mut last_t = 0.0;
        let mut out = Vec::with_capacity(along.points.len());
        for p in &along.points {
            let h = p.t - last_t;
            last_t = p.t;
            let (mut mean, mut var) = (0.0, 0.0);
            for (j, c) in along.analysed[p.at].channels.iter().enumerate() {
                let Some(s) = sensors.get(&self.outputs[j]) else {
                    continue;
                };
                let b = s.bias - s.delay as f64 * self.dt * c.y_dot;
                let sigma2 = effective_noise(s).powi(2);
                match &c.bias {
                    Bias::Offset { gain } => mean += gain * b,
                    Bias::Drift { rate, .. } => {
                        drift[j] += rate * b * h;
                        walk[j] += rate * rate * h;
                    }
                    Bias::Unbounded if b != 0.0 => return None,
                    Bias::Unbounded => {}
                }
                let table = along.analysed[p.at].spectra[j]
                    .as_deref()
                    .map(|t| (&self.grid[..], t));
                match c.noise {
                    Noise::Stationary { rms } if stationary => {
                        var += quantise::variance(
                            rms * rms,
                            table,
                            s.noise,
                            s.step(),
                            c.y_dot,
                            self.dt,
                        )
                    }
                    Noise::Stationary { .. } => {}
                    Noise::RandomWalk { .. } => var += walk[j] * sigma2 * self.dt,
                    Noise::Unbounded if sigma2 > 0.0 => return None,
                    Noise::Unbounded => {}
                }
            }
            out.push((mean + drift.iter().sum::<f64>(), var));
        }
        Some(out)
    }
}

impl Trajectory {
    /// σ of the measured excitation at `p` under `sensors`: near its threshold a noisy
    /// excitation holds the estimate where the ideal one would not.
    fn excitation_noise(&self, p: &Analysed, sensors: &IndexMap<String, Sensor>) -> f64 {
        let var: f64 = p
            .exc_dy
            .iter()
            .zip(&self.outputs)
            .filter_map(|(g, y)| sensors.get(y).map(|s| (g * effective_noise(s)).powi(2)))
            .sum();
        var.sqrt()
    }
}

/// The linear responses at every `every`-th kept sample, the regressor and the guard at
/// every kept one.
fn analyse(
    scenario: &crate::run::scenario::Scenario,
    model: &lda_synth::Model,
    design: &lda_synth::Design,
    plant_states: &[String],
    keep: &Keep,
    gradients: bool,
) -> Result<Trajectory, PredictionError> {
    use lda_synth::diagnose::robustness::Linearization;
    let dt = 1.0 / scenario.sample_rate;
    let windows = windows(scenario, model);
    let transitions: Vec<f64> = windows.iter().flatten().flat_map(|w| [w.0, w.1]).collect();
    let exclusion = crate::assess::metrics::MetricOptions::default().settle_exclusion;
    let grid = quantise::grid();
    let mut faults = IndexMap::new();
    for (slot, (fault, _)) in keep.exact.iter().enumerate() {
        let Some(od) = design.observer(fault) else {
            continue;
        };
        let fi = model.fault_index(fault).unwrap_or(usize::MAX);
        let lin = Linearization::new(design, od, false)
            .map_err(|source| PredictionError::Analysis { t: 0.0, source })?;
        let mut along = Along {
            points: Vec::with_capacity(keep.rows.len()),
            analysed: Vec::new(),
        };
        let mut coarse = (f64::NAN, f64::NAN);
        let spectrum_every = (keep.rows.len() / keep.every / SPECTRA).max(1);
        for (k, row) in keep.rows.iter().enumerate() {
            let delta = row.truth.get(fi).copied().unwrap_or(0.0);
            if k % keep.every == 0 {
                let at = point(scenario, model, plant_states, row.t, &row.x, &row.u);
                let reuse = match along.analysed.len() % spectrum_every {
                    0 => None,
                    _ => along.analysed.last().map(|a| a.spectra.clone()),
                };
                let guard = match (&reuse, gradients) {
                    (_, false) => None,
                    (Some(_), true) => along.analysed.last().and_then(|a| a.guard.clone()),
                    (None, true) => {
                        lda_synth::diagnose::robustness::guard_gradient(model, design, &lin, &at)
                            .ok()
                            .map(std::sync::Arc::new)
                    }
                };
                let (mut an, psi, exc) =
                    analysed(model, design, &lin, &at, (dt, &grid), delta, reuse)
                        .map_err(|source| PredictionError::Analysis { t: row.t, source })?;
                an.guard = guard;
                along.analysed.push(an);
                coarse = (psi, exc);
            }
            let (psi, exc) = guard(scenario, design, &lin, row).unwrap_or(coarse);
            let active = windows
                .get(fi)
                .is_some_and(|w| w.iter().any(|w| row.t >= w.0 && row.t < w.1));
            let near = transitions
                .iter()
                .any(|&tr| row.t >= tr && row.t < tr + exclusion);
            let e = row.est[slot];
            along.points.push(PointAt {
                t: row.t,
                psi: lag_matched(&e).unwrap_or(psi),
                counted: active && e.excited && !near,
                fault_free: !active,
                ideal_error: e.size - delta,
                ideal_dhat: e.additive,
                margin: exc.abs() - od.identification.min_excitation,
                at: along.analysed.len() - 1,
            });
        }
        faults.insert(fault.clone(), along);
    }
    let dips = design
        .observers
        .iter()
        .map(|od| {
            let n = (od.identification.hold_s / dt).max(1.0);
            (od.fault.clone(), (2.0 * n.ln()).max(1.0).sqrt())
        })
        .collect();
    Ok(Trajectory {
        outputs: design.outputs.clone(),
        dt,
        grid,
        closed: None,
        reads_measured: false,
        c: (0..model.p())
            .map(|m| (0..model.n()).map(|i| model.c[(m, i)]).collect())
            .collect(),

        dips,
        faults,
    })
}

/// `x` to 3 significant digits, for a message.
fn sig3(x: f64) -> f64 {
    format!("{x:.2e}").parse().unwrap_or(x)
}

/// The runtime's own lag-matched regressor ψ_f = d̂/size where it divided.
fn lag_matched(e: &lda_kernel::Estimate<f64>) -> Option<f64> {
    let psi = e.additive / e.size;
    (e.excited && psi.is_finite() && psi != 0.0).then_some(psi)
}

/// The linear responses at `at`, with ψ and the excitation there.
fn analysed(
    model: &lda_synth::Model,
    design: &lda_synth::Design,
    lin: &lda_synth::diagnose::robustness::Linearization,
    at: &lda_synth::diagnose::robustness::At,
    (dt, grid): (f64, &[f64]),
    delta: f64,
    reuse: Option<Spectra>,
) -> Result<(Analysed, f64, f64), lda_synth::diagnose::robustness::RobustnessError> {
    use lda_synth::diagnose::robustness::{local, state_rate};
    let loc = local(model, design, lin, at)?;
    let spectra = reuse.unwrap_or_else(|| {
        let p = design.outputs.len();
        std::sync::Arc::new(
            (0..p)
                .map(|m| loc.gain_squared(m, dt, delta, grid))
                .collect(),
        )
    });
    let rate = state_rate(model, at)?;
    let channels = (0..design.outputs.len())
        .map(|m| ChannelAt {
            bias: loc.bias_at(m, delta),
            noise: loc.noise_at(m, dt, delta),
            y_dot: (0..model.n()).map(|j| model.c[(m, j)] * rate[j]).sum(),
        })
        .collect();
    let an = Analysed {
        exc_dy: loc.excitation_dy.clone(),
        channels,
        spectra,
        guard: None,
    };
    Ok((an, loc.psi, loc.excitation))
}

/// ψ and the excitation at a kept sample from its outputs, signals and the parameters
/// (`None` where they need more, e.g. the observer's state).
fn guard(
    scenario: &crate::run::scenario::Scenario,
    design: &lda_synth::Design,
    lin: &lda_synth::diagnose::robustness::Linearization,
    row: &Kept,
) -> Option<(f64, f64)> {
    let t = row.t;
    let lookup = |n: &str| {
        if let Some(j) = design.outputs.iter().position(|y| y == n) {
            return row.y.get(j).copied();
        }
        if let Some((_, e)) = scenario.signals.iter().find(|(s, _)| s == n) {
            return e.eval(&|m| (m == "t").then_some(t)).ok();
        }
        design.parameters.get(n).copied()
    };
    lin.guard_at(&lookup).ok()
}

/// The active windows of every fault of the model, from the scenario's schedule.
fn windows(
    scenario: &crate::run::scenario::Scenario,
    model: &lda_synth::Model,
) -> Vec<Vec<(f64, f64)>> {
    model
        .faults
        .iter()
        .map(|f| {
            scenario
                .faults
                .iter()
                .filter(|s| s.fault == f.name && s.end > s.start)
                .map(|s| (s.start, s.end))
                .collect()
        })
        .collect()
}

/// The model's point at a sample: its states from the plant's (by name), the signals at t.
fn point(
    scenario: &crate::run::scenario::Scenario,
    model: &lda_synth::Model,
    plant_states: &[String],
    t: f64,
    x: &[f64],
    u: &[f64],
) -> lda_synth::diagnose::robustness::At {
    let mut at = lda_synth::diagnose::robustness::At::operating(model);
    for (n, v) in plant_states.iter().zip(x) {
        let _ = at.point.set(n, *v);
    }
    for (n, e) in &scenario.signals {
        if let Ok(v) = e.eval(&|m| (m == "t").then_some(t)) {
            let _ = at.point.set(n, v);
        }
    }
    at.inputs = u.to_vec();
    at
}

/// Why no threshold can be set for a fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ThresholdError {
    /// The fault-free estimate drifts or walks: no fixed threshold keeps a rate.
    #[error("the fault-free estimate of {0} drifts under these sensors (an open-loop row integrates a bias or noise): no fixed threshold holds a false-alarm rate")]
    Drifts(String),
    /// No fault-free samples after the arming time.
    #[error("{0} is never fault free after the arming time")]
    NoFaultFreeSamples(String),
}

/// P(|m + σZ| > h) for a standard normal Z.
fn exceed(m: f64, sigma: f64, h: f64) -> f64 {
    if sigma <= 0.0 {
        return f64::from(u8::from(m.abs() > h));
    }
    let tail = |x: f64| 0.5 * libm::erfc(x / std::f64::consts::SQRT_2);
    tail((h - m) / sigma) + tail((h + m) / sigma)
}

impl Trajectory {
    /// Thresholds on |d̂| for each fault such that, over the fault-free samples at
    /// t ≥ `arm_s`, the expected fraction in alarm is `alpha` under `sensors`: the d̂ of the
    /// ideal run (crosstalk) plus the bias offsets is the mean, the stationary noise the σ,
    /// Gaussian, solved by bisection.
    pub fn thresholds(
        &self,
        sensors: &IndexMap<String, Sensor>,
        alpha: f64,
        arm_s: f64,
    ) -> IndexMap<String, Result<f64, ThresholdError>> {
        self.faults
            .iter()
            .map(|(f, pts)| (f.clone(), self.threshold(f, pts, sensors, alpha, arm_s)))
            .collect()
    }

    fn threshold(
        &self,
        fault: &str,
        along: &Along,
        sensors: &IndexMap<String, Sensor>,
        alpha: f64,
        arm_s: f64,
    ) -> Result<f64, ThresholdError> {
        let mut ms = Vec::new();
        // The rate is a mean over samples: a few thousand of them pin it to far better than
        // the Gaussian model does.
        let free: Vec<&PointAt> = along
            .points
            .iter()
            .filter(|p| p.fault_free && p.t >= arm_s)
            .collect();
        let stride = (free.len() / THRESHOLD_POINTS).max(1);
        for p in free.into_iter().step_by(stride) {
            let (mut mean, mut var) = (p.ideal_dhat, 0.0);
            for (j, c) in along.analysed[p.at].channels.iter().enumerate() {
                let Some(s) = sensors.get(&self.outputs[j]) else {
                    continue;
                };
                let b = s.bias - s.delay as f64 * self.dt * c.y_dot;
                let sigma2 = effective_noise(s).powi(2);
                let walks = matches!(c.noise, Noise::RandomWalk { .. } | Noise::Unbounded);
                match (&c.bias, &c.noise) {
                    (Bias::Offset { gain }, &Noise::Stationary { rms }) if s.drift == 0.0 => {
                        mean += gain * b;
                        var += rms * rms * sigma2;
                    }
                    _ if b == 0.0 && sigma2 == 0.0 && s.drift == 0.0 => {}
                    (Bias::Offset { gain }, _) if !walks && s.drift == 0.0 => mean += gain * b,
                    _ => return Err(ThresholdError::Drifts(fault.to_string())),
                }
            }
            ms.push((mean, var.sqrt()));
        }
        if ms.is_empty() {
            return Err(ThresholdError::NoFaultFreeSamples(fault.to_string()));
        }
        let rate = |h: f64| ms.iter().map(|&(m, s)| exceed(m, s, h)).sum::<f64>() / ms.len() as f64;
        let mut hi = ms
            .iter()
            .map(|&(m, s)| m.abs() + 10.0 * s)
            .fold(f64::MIN_POSITIVE, f64::max);
        let mut lo = 0.0;
        // 80 halvings leave the bracket below f64 resolution.
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if rate(mid) > alpha {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(hi)
    }
}

/// Fill the thresholds a scenario's `detection.false_alarm` asks for: from the analysis
/// along its ideal run ([`Trajectory::thresholds`]) under its own sensors. A fault whose
/// fault-free estimate drifts gets no alarm (+∞); the returned notes say which and why.
///
/// # Errors
/// The ideal run or the analysis fails.
pub fn resolve_thresholds(
    scenario: &mut crate::run::scenario::Scenario,
    model: &lda_synth::Model,
    design: &lda_synth::Design,
) -> Result<Vec<String>, PredictionError> {
    let Some(d) = scenario.detection.as_ref() else {
        return Ok(Vec::new());
    };
    let faults: Vec<&str> = design.observers.iter().map(|o| o.fault.as_str()).collect();
    let (Some(_), false) = (
        d.false_alarm,
        d.unresolved(faults.iter().copied()).is_empty(),
    ) else {
        return Ok(Vec::new());
    };
    Ok(Trajectory::of(scenario, model, design)?.fill_thresholds(scenario))
}

impl Trajectory {
    /// Give every fault of `scenario` without a threshold the one its `false_alarm` and
    /// sensors ask for ([`Trajectory::thresholds`]), +∞ where the estimate drifts; a note per
    /// threshold set.
    pub fn fill_thresholds(&self, scenario: &mut crate::run::scenario::Scenario) -> Vec<String> {
        let sensors = &scenario.sensors;
        let Some(d) = scenario.detection.as_mut() else {
            return Vec::new();
        };
        let Some(alpha) = d.false_alarm else {
            return Vec::new();
        };
        let computed = self.thresholds(sensors, alpha, d.arm_s);
        let mut notes = Vec::new();
        let _ = d.resolve::<std::convert::Infallible>(computed.keys().map(String::as_str), |f, _| {
            Ok(match computed.get(f) {
                Some(Ok(h)) => {
                    notes.push(format!("{f}: threshold |d̂| > {h:.4e} for a false-alarm rate of {} per sample (analysis)", lda_synth::input::number::Num(alpha)));
                    *h
                }
                Some(Err(e)) => {
                    notes.push(format!("{f}: no alarm: {e}"));
                    f64::INFINITY
                }
                None => f64::INFINITY,
            })
        });
        notes
    }
}

//! What `lda replay` prints and writes to `summary.txt`: the log's timing, then per
//! instance and observer.

use lda_runtime::out::format::percent_fixed;
use lda_runtime::replay::run::Summary;

/// What the replay of the log `file` did, for people.
pub fn summary(s: &Summary, file: &str) -> String {
    let mut lines = vec![format!(
        "replay of {file}: {} samples, t {} … {} s, step {} … {} s ({} rate changes), {} gaps; \
         {:.2} s, {:.3e} samples/s",
        s.samples,
        s.t_first,
        s.t_last,
        s.dt_min,
        s.dt_max,
        s.rate_changes,
        s.gap_count,
        s.run_time_s,
        s.samples_per_s
    )];
    for g in s.gaps.iter().take(5) {
        lines.push(format!(
            "  gap of {:.6} s before row {} (t = {} s)",
            g.length_s, g.row, g.t
        ));
    }
    for i in &s.instances {
        let name = i.name.as_deref().unwrap_or("observers");
        lines.push(format!(
            "  {name}: {} start(s), {} samples held, observers {:.2} s",
            i.starts, i.held_samples, i.observer_time_s
        ));
        for (v, faults) in &i.metrics {
            for (f, m) in faults {
                lines.push(format!(
                    "    {v} {f}: rms_rel {}, max_rel {}, excluded {}",
                    percent_fixed(m.rms_rel, 3),
                    percent_fixed(m.max_rel, 3),
                    percent_fixed(m.excluded_fraction, 1)
                ));
            }
        }
    }
    lines.join("\n")
}

//! What `lda campaign` prints: rms_rel of every variant and fault over the runs
//! (`summary.txt` has every metric).

use lda_runtime::campaign::summary::Summary;
use lda_runtime::out::format::{percent_fixed, NONE};

/// The quantiles of rms_rel per variant and fault.
pub fn rms_rel(s: &Summary) -> String {
    let mut out = format!(
        "campaign {}: {} runs, {} stopped\n",
        s.campaign,
        s.runs,
        s.failed.len()
    );
    let pct = |v: Option<f64>| v.map_or(NONE.into(), |x| percent_fixed(x, 3));
    for (v, faults) in &s.variants {
        for (f, m) in faults {
            if let Some(q) = m.get("rms_rel") {
                out += &format!(
                    "  {v:6} {f}: rms_rel p05 {}, p50 {}, p95 {} ({} not finite)\n",
                    pct(q.p05),
                    pct(q.p50),
                    pct(q.p95),
                    q.non_finite
                );
            }
        }
    }
    out
}

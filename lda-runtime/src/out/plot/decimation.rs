//! Long traces reduced for drawing: per pixel column the first, minimum, maximum and last
//! samples are kept, so the envelope (single-sample spikes included) stays visible while a
//! 30 000-point trace is drawn with a few thousand vertices.

/// Reduces a trace for drawing into `columns` pixel columns spanning `t_range`.
///
/// Returns the finite pieces of the trace (a non-finite `t` or `y` ends a piece), each
/// reduced so that for every column only the first, minimum, maximum and last samples
/// falling into it are kept, in time order. The minimum and maximum of every column
/// therefore survive, so spikes remain visible. Samples outside `t_range` are clamped
/// into the first/last column. Slices of different lengths are truncated to the
/// shorter one.
pub fn decimate(t: &[f64], y: &[f64], t_range: (f64, f64), columns: usize) -> Vec<Vec<(f64, f64)>> {
    let columns = columns.max(1);
    let (t0, t1) = t_range;
    let span = t1 - t0;
    let scale = if span.is_finite() && span > 0.0 {
        columns as f64 / span
    } else {
        0.0
    };
    let column_of = |tv: f64| -> usize {
        let c = ((tv - t0) * scale).floor();
        if c.is_nan() || c < 0.0 {
            0
        } else {
            (c as usize).min(columns - 1)
        }
    };

    struct Bucket {
        col: usize,
        first: usize,
        min: usize,
        max: usize,
        last: usize,
    }
    fn flush(b: &Bucket, t: &[f64], y: &[f64], out: &mut Vec<(f64, f64)>) {
        let mut idx = [b.first, b.min, b.max, b.last];
        idx.sort_unstable();
        let mut prev = usize::MAX;
        for i in idx {
            if i != prev {
                out.push((t[i], y[i]));
                prev = i;
            }
        }
    }

    let n = t.len().min(y.len());
    let mut pieces = Vec::new();
    let mut piece: Vec<(f64, f64)> = Vec::new();
    let mut bucket: Option<Bucket> = None;
    for i in 0..n {
        let (tv, yv) = (t[i], y[i]);
        if !(tv.is_finite() && yv.is_finite()) {
            if let Some(b) = bucket.take() {
                flush(&b, t, y, &mut piece);
            }
            if !piece.is_empty() {
                pieces.push(std::mem::take(&mut piece));
            }
            continue;
        }
        let col = column_of(tv);
        match &mut bucket {
            Some(b) if b.col == col => {
                if yv < y[b.min] {
                    b.min = i;
                }
                if yv > y[b.max] {
                    b.max = i;
                }
                b.last = i;
            }
            _ => {
                if let Some(b) = bucket.take() {
                    flush(&b, t, y, &mut piece);
                }
                bucket = Some(Bucket {
                    col,
                    first: i,
                    min: i,
                    max: i,
                    last: i,
                });
            }
        }
    }
    if let Some(b) = bucket.take() {
        flush(&b, t, y, &mut piece);
    }
    if !piece.is_empty() {
        pieces.push(piece);
    }
    pieces
}

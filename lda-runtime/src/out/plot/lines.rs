//! Polylines in pixels: a round brush for wide raster lines, dashes measured along the line,
//! and a line clipped to a y band (cut where it crosses a bound).

/// Pixel offsets of a round brush `width` pixels wide (a single pixel for width 1).
pub(super) fn brush(width: u32) -> Vec<(i32, i32)> {
    if width <= 1 {
        return vec![(0, 0)];
    }
    let w = width as i32;
    let lo = -(w - 1) / 2;
    let hi = lo + w - 1;
    let c = (lo + hi) as f64 / 2.0;
    let r2 = (width as f64 / 2.0).powi(2) + 0.25;
    let mut out = Vec::new();
    for dx in lo..=hi {
        for dy in lo..=hi {
            let (fx, fy) = (dx as f64 - c, dy as f64 - c);
            if width <= 2 || fx * fx + fy * fy <= r2 {
                out.push((dx, dy));
            }
        }
    }
    out
}

/// Splits a pixel polyline into dashes `on` px long separated by `off` px gaps
/// (measured along the line) and calls `f` with each dash.
pub(super) fn for_each_dash<E>(
    pts: &[(i32, i32)],
    on: f64,
    off: f64,
    mut f: impl FnMut(&[(i32, i32)]) -> Result<(), E>,
) -> Result<(), E> {
    let Some(&first) = pts.first() else {
        return Ok(());
    };
    let to_i = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    let mut start = (first.0 as f64, first.1 as f64);
    let mut solid = true;
    let mut dist = 0.0;
    let mut dash: Vec<(i32, i32)> = vec![first];
    for &p in &pts[1..] {
        let end = (p.0 as f64, p.1 as f64);
        while start != end {
            let (dx, dy) = (end.0 - start.0, end.1 - start.1);
            let d = dx.hypot(dy);
            let len = if solid { on } else { off };
            let left = len - dist;
            if left < d {
                let k = left / d;
                start = (start.0 + dx * k, start.1 + dy * k);
                dist = len;
            } else {
                start = end;
                dist += d;
            }
            if solid {
                dash.push(to_i(start));
            }
            if dist >= len {
                if solid {
                    f(&dash)?;
                    dash.clear();
                } else {
                    dash.push(to_i(start));
                }
                dist = 0.0;
                solid = !solid;
            }
        }
    }
    if dash.len() > 1 {
        f(&dash)?;
    }
    Ok(())
}

/// The parts of a polyline inside `lo ≤ y ≤ hi`, cut where it crosses a bound (a line
/// leaving a zoomed axis ends at its edge rather than being drawn over the labels).
pub(super) fn clip_y(piece: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: &(f64, f64)| p.1 >= lo && p.1 <= hi;
    if piece.iter().all(inside) {
        return vec![piece.to_vec()];
    }
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    if let Some(p) = piece.first().filter(|p| inside(p)) {
        cur.push(*p);
    }
    for w in piece.windows(2) {
        let (q, p) = (w[0], w[1]);
        let dy = p.1 - q.1;
        // The part [s0, s1] of the segment q→p (as fractions of it) within the band.
        let (s0, s1) = if dy == 0.0 {
            if inside(&q) {
                (0.0, 1.0)
            } else {
                (1.0, 0.0)
            }
        } else {
            let (a, b) = ((lo - q.1) / dy, (hi - q.1) / dy);
            (a.min(b).max(0.0), a.max(b).min(1.0))
        };
        if s0 > s1 {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            continue;
        }
        let at = |s: f64| (q.0 + s * (p.0 - q.0), (q.1 + s * dy).clamp(lo, hi));
        if s0 > 0.0 || cur.is_empty() {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            cur.push(at(s0));
        }
        cur.push(at(s1));
        if s1 < 1.0 {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::clip_y;

    #[test]
    fn clipping_cuts_lines_at_the_bounds() {
        // Up through the top bound and back: two pieces ending and starting on it.
        let line = [(0.0, 0.0), (1.0, 2.0), (2.0, 0.0)];
        assert_eq!(
            clip_y(&line, -1.0, 1.0),
            vec![vec![(0.0, 0.0), (0.5, 1.0)], vec![(1.5, 1.0), (2.0, 0.0)]]
        );
        // Wholly outside: nothing; wholly inside: unchanged.
        assert!(clip_y(&[(0.0, 5.0), (1.0, 6.0)], -1.0, 1.0).is_empty());
        assert_eq!(clip_y(&line, -1.0, 3.0), vec![line.to_vec()]);
        // A segment crossing the whole band keeps its middle.
        assert_eq!(
            clip_y(&[(0.0, -2.0), (4.0, 2.0)], -1.0, 1.0),
            vec![vec![(1.0, -1.0), (3.0, 1.0)]]
        );
    }
}

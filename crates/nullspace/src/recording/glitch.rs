//! Glitches in recorded trajectories: quaternion sign flips and isolated jumps.
//!
//! Both work on an `alive` mask over the rows of one demonstration, so a dropped row is never
//! used again as a neighbour. Rows are `n×p` row-major.

/// Dot product of the quaternions in columns `c` of rows `i` and `j`.
fn qdot(values: &[f64], p: usize, c: &[usize; 4], i: usize, j: usize) -> f64 {
    c.iter().map(|&k| values[i * p + k] * values[j * p + k]).sum()
}

/// Quaternion sign handling for the quaternion in columns `cols` (any component order, as the
/// sign test only needs dot products).
///
/// `q` and `−q` are the same rotation, so a sign change between consecutive rows is either a
/// glitch or a change of hemisphere by the recorder. A run of at most `max_flip_rows` rows whose
/// sign differs from the rows on both sides (or the one side, at an end), which together are
/// longer than `max_flip_rows`, is a sign-flip glitch: those rows are dropped
/// (`alive[i] = false`) and returned, shortest run first. (Rows flipping sign back and forth all
/// the time, as a recorder that forces `w ≥ 0` does near `w = 0`, are no glitches.) Every other sign change is a
/// hemisphere switch and is made continuous by negating the rows after it, so the kept
/// quaternions never change sign between consecutive rows; the number of such switches is
/// returned second.
pub fn quaternion_sign_flips(
    values: &mut [f64],
    p: usize,
    cols: &[usize; 4],
    max_flip_rows: usize,
    alive: &mut [bool],
) -> (Vec<usize>, usize) {
    let rows: Vec<usize> = (0..alive.len()).filter(|&i| alive[i]).collect();
    if rows.len() < 2 {
        return (Vec::new(), 0);
    }
    // Runs of rows with the same raw sign (relative to the first kept row).
    let mut runs: Vec<(usize, usize)> = Vec::new(); // [start, end) into `rows`
    let mut start = 0;
    for k in 1..rows.len() {
        if qdot(values, p, cols, rows[k], rows[k - 1]) < 0.0 {
            runs.push((start, k));
            start = k;
        }
    }
    runs.push((start, rows.len()));
    // A run is (kept length, its rows' spans). Dropping a short run merges its neighbours, which
    // share a sign; the shortest droppable run goes first, so a glitch right next to a hemisphere
    // switch is the one dropped, not the rows between them.
    let mut runs: Vec<(usize, Vec<(usize, usize)>)> = runs.into_iter().map(|r| (r.1 - r.0, vec![r])).collect();
    let mut flips = Vec::new();
    loop {
        let neighbours = |m: usize, runs: &[(usize, Vec<(usize, usize)>)]| {
            m.checked_sub(1).map_or(0, |b| runs[b].0) + runs.get(m + 1).map_or(0, |a| a.0)
        };
        let pick = (0..runs.len())
            .filter(|&m| runs[m].0 <= max_flip_rows && neighbours(m, &runs) > max_flip_rows)
            .min_by_key(|&m| runs[m].0);
        let Some(m) = pick else { break };
        let (_, spans) = runs.remove(m);
        for (a, b) in spans {
            flips.extend(a..b);
        }
        if m > 0 && m < runs.len() {
            let (len, spans) = runs.remove(m);
            runs[m - 1].0 += len;
            runs[m - 1].1.extend(spans);
        }
    }
    flips.sort_unstable();
    for &k in &flips {
        alive[rows[k]] = false;
    }
    // Continuity over the rows that remain: each raw sign change toggles the sign applied from
    // then on.
    let mut switches = 0;
    let mut negate = false;
    let mut prev_raw: Option<[f64; 4]> = None;
    for i in (0..alive.len()).filter(|&i| alive[i]) {
        let raw = cols.map(|c| values[i * p + c]);
        if let Some(pr) = prev_raw {
            if raw.iter().zip(&pr).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                switches += 1;
                negate = !negate;
            }
        }
        if negate {
            for &c in cols {
                values[i * p + c] = -values[i * p + c];
            }
        }
        prev_raw = Some(raw);
    }
    (flips.into_iter().map(|k| rows[k]).collect(), switches)
}

/// The 90th percentile of `v` (which it reorders); 0 for an empty slice.
fn percentile90(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let k = ((v.len() - 1) as f64 * 0.9).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    *x
}

/// The median of `v` (which it reorders); 0 for an empty slice.
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let k = v.len() / 2;
    let odd = v.len() % 2 == 1;
    let (lo, x, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    if odd {
        *x
    } else {
        0.5 * (*x + lo.iter().copied().fold(f64::NEG_INFINITY, f64::max))
    }
}

/// Kept rows on each side whose steps set a row's local step scale.
const LOCAL_ROWS: usize = 8;

/// Per column, the 90th-percentile absolute step between consecutive kept rows (never below
/// round-off): the global step scale of [`isolated_jumps`].
pub fn step_scales(values: &[f64], p: usize, alive: &[bool]) -> Vec<f64> {
    let rows: Vec<usize> = (0..alive.len()).filter(|&i| alive[i]).collect();
    (0..p)
        .map(|c| {
            let mut steps: Vec<f64> =
                rows.windows(2).map(|w| (values[w[1] * p + c] - values[w[0] * p + c]).abs()).collect();
            let size = rows.iter().map(|&i| values[i * p + c].abs()).fold(0.0, f64::max);
            percentile90(&mut steps).max(1e-11 * (1.0 + size))
        })
        .collect()
}

/// Drops isolated jumps: rows that lie far from the line through their kept neighbours, in real
/// time (an end row is compared with the extrapolation of its two kept neighbours).
///
/// "Far" is `factor ×` the local step: the median absolute step between consecutive kept rows
/// among the `LOCAL_ROWS` on each side, leaving out the two steps into and out of the row
/// itself, and at least a tenth of the column's global step `scales[c]` (so a column at rest,
/// or starting to move from exact rest, is not held to a zero scale). A row is a jump in column
/// `c` when it is far from the line through its neighbours and far from both neighbours, so the
/// clean rows next to a glitch, which have one far step only, are never taken for it. An end
/// row has no "and back": it is a jump when it is far from its neighbour, measured against the
/// full global step as well, while the neighbour's next step is not far, so a fast start or
/// stop of a real motion is kept. Its score is `max_c |x_ic − x̂_ic| / far_ic` over
/// the columns where it is a jump; the row with the largest score above 1 is dropped, the rows
/// around it re-scored without it, and so on. Glitches must be isolated: one clean row between
/// two glitches looks like a glitch itself. Returns the dropped rows in ascending order.
pub fn isolated_jumps(
    t: &[f64],
    values: &[f64],
    p: usize,
    factor: f64,
    scales: &[f64],
    alive: &mut [bool],
) -> Vec<usize> {
    let n = alive.len();
    // Doubly linked list over kept rows.
    let mut prev: Vec<Option<usize>> = vec![None; n];
    let mut next: Vec<Option<usize>> = vec![None; n];
    let kept: Vec<usize> = (0..n).filter(|&i| alive[i]).collect();
    for w in kept.windows(2) {
        next[w[0]] = Some(w[1]);
        prev[w[1]] = Some(w[0]);
    }
    let mut count = kept.len();
    let walk = |start: Option<usize>, links: &[Option<usize>], k: usize| -> Vec<usize> {
        let mut out = Vec::with_capacity(k);
        let mut at = start;
        while let Some(j) = at {
            if out.len() == k {
                break;
            }
            out.push(j);
            at = links[j];
        }
        out
    };
    let score = |i: usize, prev: &[Option<usize>], next: &[Option<usize>], count: usize| -> f64 {
        if count < 3 {
            return 0.0;
        }
        let before = walk(prev[i], prev, LOCAL_ROWS);
        let after = walk(next[i], next, LOCAL_ROWS);
        // `a`, `b`: the rows the prediction of row i comes from; `far_side`: the row beyond the
        // neighbour at an end, whose step must look normal for row i (not the neighbour) to be
        // the glitch.
        let (a, b, end) = match (before.first(), after.first()) {
            (Some(&a), Some(&b)) => (a, b, None),
            (None, Some(&a)) => match after.get(1) {
                Some(&b) => (a, b, Some((a, b))),
                None => return 0.0,
            },
            (Some(&b), None) => match before.get(1) {
                Some(&a) => (a, b, Some((b, a))),
                None => return 0.0,
            },
            (None, None) => return 0.0,
        };
        let f = (t[i] - t[a]) / (t[b] - t[a]);
        let mut steps = Vec::with_capacity(2 * LOCAL_ROWS);
        (0..p)
            .map(|c| {
                steps.clear();
                for side in [&before, &after] {
                    steps.extend(side.windows(2).map(|w| (values[w[1] * p + c] - values[w[0] * p + c]).abs()));
                }
                let x = |j: usize| values[j * p + c];
                if end.is_none() && !steps.is_empty() {
                    // A row is far only if both its steps exceed `factor × local`: when at most
                    // (m − 1)/2 of the m local steps are below `smaller step / factor`, the median
                    // is not, and the row is not far (skips the median on smooth data; exact:
                    // the bound is raised a little above rounding, so it only skips less often).
                    let bound = (x(i) - x(a)).abs().min((x(b) - x(i)).abs()) / factor * (1.0 + 1e-9);
                    if steps.iter().filter(|&&s| s < bound).count() <= (steps.len() - 1) / 2 {
                        return 0.0;
                    }
                }
                let local = median(&mut steps);
                let thr = factor * local.max(0.1 * scales[c]);
                let off_line = (x(i) - (x(a) + f * (x(b) - x(a)))).abs();
                // A jump away and back: both steps touching row i are far, not just one (the
                // rows next to a glitch have one far step only).
                let (far, thr) = match end {
                    None => ((x(i) - x(a)).abs() > thr && (x(b) - x(i)).abs() > thr, thr),
                    Some((near, beyond)) => {
                        let end_thr = factor * local.max(scales[c]);
                        ((x(i) - x(near)).abs() > end_thr && (x(beyond) - x(near)).abs() <= thr, end_thr)
                    }
                };
                if far {
                    off_line / thr
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max)
    };
    let mut scores = vec![0.0; n];
    for &i in &kept {
        scores[i] = score(i, &prev, &next, count);
    }
    let mut dropped = Vec::new();
    loop {
        let best = (0..n).filter(|&i| alive[i]).max_by(|&a, &b| scores[a].total_cmp(&scores[b]));
        let Some(i) = best else { break };
        if !(scores[i] > 1.0) {
            break;
        }
        alive[i] = false;
        dropped.push(i);
        count -= 1;
        let (a, b) = (prev[i], next[i]);
        if let Some(a) = a {
            next[a] = b;
        }
        if let Some(b) = b {
            prev[b] = a;
        }
        // Every row whose neighbourhood held row i.
        let mut touch = walk(a, &prev, LOCAL_ROWS + 1);
        touch.extend(walk(b, &next, LOCAL_ROWS + 1));
        for j in touch {
            scores[j] = score(j, &prev, &next, count);
        }
    }
    dropped.sort_unstable();
    dropped
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isolated_quaternion_flip_is_dropped_and_hemisphere_switch_made_continuous() {
        // A slow rotation about z: q = (0, 0, sin(a/2), cos(a/2)).
        let n = 30;
        let mut v: Vec<f64> = (0..n)
            .flat_map(|i| {
                let a = 0.05 * i as f64;
                [0.0, 0.0, (a / 2.0).sin(), (a / 2.0).cos()]
            })
            .collect();
        for c in 0..4 {
            v[7 * 4 + c] = -v[7 * 4 + c]; // glitch: one row flipped
        }
        for i in 20..n {
            for c in 0..4 {
                v[i * 4 + c] = -v[i * 4 + c]; // the recorder switched hemisphere for good
            }
        }
        let mut alive = vec![true; n];
        let (flips, switches) = quaternion_sign_flips(&mut v, 4, &[0, 1, 2, 3], 3, &mut alive);
        assert_eq!(flips, vec![7]);
        assert_eq!(switches, 1);
        assert!(!alive[7] && alive.iter().filter(|a| !**a).count() == 1);
        for i in (1..n).filter(|&i| alive[i] && alive[i - 1]) {
            assert!(qdot(&v, 4, &[0, 1, 2, 3], i, i - 1) > 0.0, "sign change at {i}");
        }
    }

    #[test]
    fn jump_is_dropped_and_its_neighbours_kept() {
        let n = 50;
        let t: Vec<f64> = (0..n).map(|i| 0.02 * i as f64 + if i % 2 == 0 { 0.003 } else { -0.003 }).collect();
        let mut v: Vec<f64> = t.iter().map(|s| (3.0 * s).sin()).collect();
        v[10] += 1.0;
        v[0] -= 1.0; // an end row too
        let mut alive = vec![true; n];
        let scales = step_scales(&v, 1, &alive);
        let d = isolated_jumps(&t, &v, 1, 8.0, &scales, &mut alive);
        assert_eq!(d, vec![0, 10]);
    }
}

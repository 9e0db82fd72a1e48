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
/// sign differs from the longer runs on both sides (or the one side, at an end) is a sign-flip
/// glitch: those rows are dropped (`alive[i] = false`) and returned. Every other sign change is a
/// hemisphere switch and is made continuous by negating the rows after it, so the kept
/// quaternions never change sign between consecutive rows; the number of such switches is
/// returned second.
pub fn quaternion_sign_flips(values: &mut [f64], p: usize, cols: &[usize; 4], max_flip_rows: usize, alive: &mut [bool]) -> (Vec<usize>, usize) {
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
    let len = |r: &(usize, usize)| r.1 - r.0;
    let mut flips = Vec::new();
    for (m, r) in runs.iter().enumerate() {
        if len(r) > max_flip_rows {
            continue;
        }
        let before = m.checked_sub(1).map(|b| len(&runs[b]) > max_flip_rows);
        let after = runs.get(m + 1).map(|a| len(a) > max_flip_rows);
        let glitch = match (before, after) {
            (Some(b), Some(a)) => a && b,
            (Some(b), None) => b,
            (None, Some(a)) => a,
            (None, None) => false,
        };
        if glitch {
            flips.extend(r.0..r.1);
        }
    }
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

/// Jump thresholds per column: `factor ×` the 90th percentile of the absolute step between
/// consecutive kept rows, with a floor at round-off level. A step percentile rather than a mean
/// keeps the glitches themselves (a small fraction of the rows) from raising the threshold.
pub fn jump_thresholds(values: &[f64], p: usize, factor: f64, alive: &[bool]) -> Vec<f64> {
    let rows: Vec<usize> = (0..alive.len()).filter(|&i| alive[i]).collect();
    (0..p)
        .map(|c| {
            let mut steps: Vec<f64> = rows.windows(2).map(|w| (values[w[1] * p + c] - values[w[0] * p + c]).abs()).collect();
            let scale = rows.iter().map(|&i| values[i * p + c].abs()).fold(0.0, f64::max);
            (factor * percentile90(&mut steps)).max(1e-12 * (1.0 + scale))
        })
        .collect()
}

/// Drops isolated jumps: rows that lie far from the line through their kept neighbours, in real
/// time (the end rows are compared with the extrapolation of their two kept neighbours).
///
/// A row's score is `max_c |x_ic − x̂_ic| / threshold_c`. The row with the largest score above 1 is
/// dropped, its neighbours are re-scored without it, and so on: a glitch of height `g` displaces
/// its neighbours' predictions by less than `g`, so it always goes before them and clean rows next
/// to a glitch are kept. Returns the dropped rows in ascending order.
pub fn isolated_jumps(t: &[f64], values: &[f64], p: usize, thresholds: &[f64], alive: &mut [bool]) -> Vec<usize> {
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
    let score = |i: usize, prev: &[Option<usize>], next: &[Option<usize>], count: usize| -> f64 {
        if count < 3 {
            return 0.0;
        }
        let (a, b) = match (prev[i], next[i]) {
            (Some(a), Some(b)) => (a, b),
            (None, Some(a)) => match next[a] {
                Some(b) => (a, b),
                None => return 0.0,
            },
            (Some(b), None) => match prev[b] {
                Some(a) => (a, b),
                None => return 0.0,
            },
            (None, None) => return 0.0,
        };
        let f = (t[i] - t[a]) / (t[b] - t[a]);
        (0..p)
            .map(|c| {
                let (xa, xb) = (values[a * p + c], values[b * p + c]);
                (values[i * p + c] - (xa + f * (xb - xa))).abs() / thresholds[c]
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
        // Rows whose prediction could have used row i: two kept rows on each side.
        let mut touch = Vec::with_capacity(4);
        let mut k = a;
        for _ in 0..2 {
            if let Some(j) = k {
                touch.push(j);
                k = prev[j];
            }
        }
        let mut k = b;
        for _ in 0..2 {
            if let Some(j) = k {
                touch.push(j);
                k = next[j];
            }
        }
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
        let mut v: Vec<f64> = (0..n).flat_map(|i| {
            let a = 0.05 * i as f64;
            [0.0, 0.0, (a / 2.0).sin(), (a / 2.0).cos()]
        }).collect();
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
        let thr = jump_thresholds(&v, 1, 5.0, &alive);
        let d = isolated_jumps(&t, &v, 1, &thr, &mut alive);
        assert_eq!(d, vec![0, 10]);
    }
}

//! Choosing attitudes: a greedy start and Fedorov-style exchanges on a smooth stand-in for the
//! worst parameter σ.
//!
//! Each probe's information is `M_i = Σ x' x'ᵀ` over its rows, with `x'` the residual gradient
//! in parameters scaled to nT at the field (`k` and `θ` times F, `b` as is), so every diagonal of
//! `C_i = M_i⁻¹` is a squared field error up to the common row variance. The criterion is
//! `Φ = Σ_i Σ_j (C_i,jj / τ)^Q` with `Q` large: a smooth maximum of the diagonals (minimising it
//! lowers the worst σ while still rewarding the others), `τ` the current largest diagonal so the
//! powers neither overflow nor vanish together. Adding a row, removing one or swapping one for a
//! candidate changes `C_i` by rank-one updates (Sherman–Morrison), so a trial costs O(p) per probe
//! (p parameters).
//! Everything is deterministic: candidates are tried in index order and ties keep the earlier one.

use crate::linalg::{add_outer, mat_vec, spd_inverse};

/// The power of the smooth maximum.
const Q: i32 = 8;
/// Regularisation of the information before the design holds as many rows as parameters
/// (relative to one row's).
const RIDGE: f64 = 1e-9;
/// Exchange passes at most (each pass tries every design row against every candidate).
const MAX_PASSES: usize = 30;
/// A swap must lower Φ by at least this fraction.
const MIN_GAIN: f64 = 1e-9;

/// The rows each candidate would add, per probe, in scaled parameters.
pub(crate) struct Problem<'a, const P: usize> {
    /// `candidates[i][c]`: probe i's row at candidate c.
    pub(crate) candidates: &'a [Vec<[f64; P]>],
    /// `fixed[i]`: probe i's rows already recorded (a continued session), kept in every design.
    pub(crate) fixed: &'a [Vec<[f64; P]>],
    /// Candidates that may not be chosen.
    pub(crate) forbidden: &'a [bool],
}

struct State<const P: usize> {
    chosen: Vec<usize>,
    used: Vec<bool>,
    /// Per probe, `M_i⁻¹`.
    inverse: Vec<[[f64; P]; P]>,
    /// Per probe and candidate, `M_i⁻¹ x'_c`.
    projected: Vec<Vec<[f64; P]>>,
}

impl<const P: usize> Problem<'_, P> {
    fn probes(&self) -> usize {
        self.candidates.len()
    }

    fn count(&self) -> usize {
        self.candidates.first().map_or(0, Vec::len)
    }

    fn state(&self, chosen: Vec<usize>) -> Option<State<P>> {
        let mut used = vec![false; self.count()];
        for &c in &chosen {
            used[c] = true;
        }
        let mut state = State {
            chosen,
            used,
            inverse: Vec::new(),
            projected: Vec::new(),
        };
        self.refresh(&mut state)?;
        Some(state)
    }

    /// Recomputes every `M_i⁻¹` from the rows (no drift from repeated updates).
    fn refresh(&self, state: &mut State<P>) -> Option<()> {
        state.inverse.clear();
        state.projected.clear();
        for i in 0..self.probes() {
            let mut m = [[0.0; P]; P];
            for x in &self.fixed[i] {
                add_outer(&mut m, 1.0, x, x);
            }
            for &c in &state.chosen {
                let x = &self.candidates[i][c];
                add_outer(&mut m, 1.0, x, x);
            }
            for (j, row) in m.iter_mut().enumerate() {
                row[j] += RIDGE;
            }
            let inverse = spd_inverse(&m)?;
            state.projected.push(
                self.candidates[i]
                    .iter()
                    .map(|x| mat_vec(&inverse, x))
                    .collect(),
            );
            state.inverse.push(inverse);
        }
        Some(())
    }

    /// The largest diagonal over every probe: the scale τ of Φ.
    fn scale(state: &State<P>) -> f64 {
        state
            .inverse
            .iter()
            .flat_map(|c| (0..P).map(move |j| c[j][j]))
            .fold(f64::MIN_POSITIVE, f64::max)
    }

    fn phi(state: &State<P>, tau: f64) -> f64 {
        state
            .inverse
            .iter()
            .flat_map(|c| (0..P).map(move |j| (c[j][j] / tau).powi(Q)))
            .sum()
    }

    /// Φ after adding candidate `c`.
    fn phi_added(&self, state: &State<P>, c: usize, tau: f64) -> f64 {
        let mut phi = 0.0;
        for i in 0..self.probes() {
            let v = &state.projected[i][c];
            let x = &self.candidates[i][c];
            let den = 1.0 + dot(x, v);
            for j in 0..P {
                phi += ((state.inverse[i][j][j] - v[j] * v[j] / den) / tau).powi(Q);
            }
        }
        phi
    }

    /// Φ after replacing the design's candidate `a` by candidate `c` (add, then remove).
    fn phi_swapped(&self, state: &State<P>, a: usize, c: usize, tau: f64) -> f64 {
        let mut phi = 0.0;
        for i in 0..self.probes() {
            let (xa, xc) = (&self.candidates[i][a], &self.candidates[i][c]);
            let (va, vc) = (&state.projected[i][a], &state.projected[i][c]);
            let den_add = 1.0 + dot(xc, vc);
            let d_ac = dot(xa, vc);
            let e = dot(xa, va) - d_ac * d_ac / den_add;
            let den_remove = 1.0 - e;
            if !(den_remove > 1e-12) {
                return f64::INFINITY;
            }
            for j in 0..P {
                let added = state.inverse[i][j][j] - vc[j] * vc[j] / den_add;
                let w = va[j] - vc[j] * d_ac / den_add;
                phi += ((added + w * w / den_remove) / tau).powi(Q);
            }
        }
        phi
    }

    /// `count` candidates: from `start` (filled up greedily when short) improved by exchanges.
    pub(crate) fn solve(&self, count: usize, start: &[usize]) -> Option<Vec<usize>> {
        let mut state = self.state(start.to_vec())?;
        while state.chosen.len() < count {
            let tau = Self::scale(&state);
            let best = (0..self.count())
                .filter(|&c| !state.used[c] && !self.forbidden[c])
                .map(|c| (c, self.phi_added(&state, c, tau)))
                .min_by(|x, y| x.1.total_cmp(&y.1))?;
            state.chosen.push(best.0);
            state.used[best.0] = true;
            self.refresh(&mut state)?;
        }
        for _ in 0..MAX_PASSES {
            let mut improved = false;
            for position in 0..state.chosen.len() {
                let tau = Self::scale(&state);
                let current = Self::phi(&state, tau);
                let a = state.chosen[position];
                let best = (0..self.count())
                    .filter(|&c| !state.used[c] && !self.forbidden[c])
                    .map(|c| (c, self.phi_swapped(&state, a, c, tau)))
                    .min_by(|x, y| x.1.total_cmp(&y.1));
                if let Some((c, phi)) = best
                    && phi < current * (1.0 - MIN_GAIN)
                {
                    state.chosen[position] = c;
                    state.used[a] = false;
                    state.used[c] = true;
                    self.refresh(&mut state)?;
                    improved = true;
                }
            }
            if !improved {
                break;
            }
        }
        Some(state.chosen)
    }
}

fn dot<const P: usize>(a: &[f64; P], b: &[f64; P]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows of a toy problem: one probe, unit vectors along each axis plus mixtures.
    fn toy() -> Vec<Vec<[f64; 9]>> {
        let mut rows = Vec::new();
        for i in 0..9 {
            let mut x = [0.0; 9];
            x[i] = 1.0;
            rows.push(x);
            let mut weak = [0.0; 9];
            weak[i] = 0.3;
            rows.push(weak);
        }
        vec![rows]
    }

    #[test]
    fn the_updates_agree_with_a_fresh_inverse() {
        let candidates = vec![
            (0..30)
                .map(|c| std::array::from_fn(|j| ((c * 5 + j * 7) % 13) as f64 / 6.0 - 1.0))
                .collect::<Vec<[f64; 9]>>(),
        ];
        let fixed = vec![Vec::new()];
        let forbidden = vec![false; 30];
        let p = Problem {
            candidates: &candidates,
            fixed: &fixed,
            forbidden: &forbidden,
        };
        let start: Vec<usize> = (0..12).collect();
        let state = p.state(start.clone()).unwrap();
        let tau = Problem::scale(&state);
        let mut added = start.clone();
        added.push(20);
        let want = Problem::phi(&p.state(added).unwrap(), tau);
        let got = p.phi_added(&state, 20, tau);
        assert!((got - want).abs() < 1e-9 * want, "{got} vs {want}");
        let mut swapped = start.clone();
        swapped[3] = 25;
        let want = Problem::phi(&p.state(swapped).unwrap(), tau);
        let got = p.phi_swapped(&state, 3, 25, tau);
        assert!((got - want).abs() < 1e-9 * want, "{got} vs {want}");
    }

    #[test]
    fn exchanges_prefer_the_strong_rows() {
        let candidates = toy();
        let fixed = vec![Vec::new()];
        let forbidden = vec![false; candidates[0].len()];
        let p = Problem {
            candidates: &candidates,
            fixed: &fixed,
            forbidden: &forbidden,
        };
        // Start from all the weak rows: every one must be exchanged for its strong twin.
        let weak: Vec<usize> = (0..9).map(|i| 2 * i + 1).collect();
        let mut chosen = p.solve(9, &weak).unwrap();
        chosen.sort_unstable();
        assert_eq!(chosen, (0..9).map(|i| 2 * i).collect::<Vec<_>>());
        // Greedy from nothing picks the nine strong rows first.
        let mut greedy = p.solve(9, &[]).unwrap();
        greedy.sort_unstable();
        assert_eq!(greedy, (0..9).map(|i| 2 * i).collect::<Vec<_>>());
    }
}

//! The field gradient along the bar: finite differences between consecutive probes.
//!
//! For the pair (i, i+1) with baseline `d = p_{i+1} − p_i` (m, common frame) and length `L = |d|`,
//! the gradient is `g = (B_{i+1} − B_i) / L` per component, nT/m. For a field that is linear over the
//! bar, `B(p) = B₀ + G p`, this is exactly `G d̂`: the directional derivative along the baseline.
//! Probes must be ordered along the bar; positions are validated once, in [`Baselines::new`], so the
//! per-epoch loops never re-check them.

use fluxcal_model::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

use crate::alignment::{Alignment, DifferenceStats};
use crate::error::{AlignError, Result};

/// The gradient of one consecutive pair of probes at one epoch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gradient {
    /// The probes `[i, i + 1]`: the gradient is `(B_{i+1} − B_i) / L`.
    pub pair: [usize; 2],
    /// `p_{i+1} − p_i`, m.
    pub baseline_m: Vec3,
    /// `|p_{i+1} − p_i|`, m.
    pub baseline_length_m: f64,
    /// Component differences over the baseline length, nT/m (common frame).
    pub gradient_nt_per_m: Vec3,
}

/// Validated probe positions: consecutive baselines and their inverse lengths.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Baselines {
    positions_m: Vec<Vec3>,
    baselines_m: Vec<Vec3>,
    inverse_lengths: Vec<f64>,
}

impl Baselines {
    /// Checks positions (m, common frame, one per probe in order along the bar): at least two,
    /// finite, and no two consecutive probes at the same place.
    pub fn new(positions_m: &[Vec3]) -> Result<Self> {
        if positions_m.len() < 2 {
            return Err(AlignError::InvalidPositions {
                text: format!(
                    "{} position(s) given: a gradient needs at least two probes",
                    positions_m.len()
                ),
            });
        }
        if let Some(i) = positions_m
            .iter()
            .position(|p| p.iter().any(|x| !x.is_finite()))
        {
            return Err(AlignError::InvalidPositions {
                text: format!("position of probe {i} is not finite: {:?}", positions_m[i]),
            });
        }
        let mut baselines_m = Vec::with_capacity(positions_m.len() - 1);
        let mut inverse_lengths = Vec::with_capacity(positions_m.len() - 1);
        for (i, w) in positions_m.windows(2).enumerate() {
            let d = [w[1][0] - w[0][0], w[1][1] - w[0][1], w[1][2] - w[0][2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            // 1 µm: anything shorter is a typo, and its inverse would amplify noise by 1e6.
            // (Positions are finite here, so `len` is not NaN.)
            if len < 1e-6 {
                return Err(AlignError::InvalidPositions {
                    text: format!(
                        "probes {i} and {} are {len:e} m apart: baselines must be ≥ 1 µm",
                        i + 1
                    ),
                });
            }
            baselines_m.push(d);
            inverse_lengths.push(1.0 / len);
        }
        Ok(Baselines {
            positions_m: positions_m.to_vec(),
            baselines_m,
            inverse_lengths,
        })
    }

    /// Number of probes.
    pub fn probes(&self) -> usize {
        self.positions_m.len()
    }

    /// Number of consecutive pairs (probes − 1).
    pub fn pairs(&self) -> usize {
        self.baselines_m.len()
    }

    /// The probe positions, m.
    pub fn positions_m(&self) -> &[Vec3] {
        &self.positions_m
    }

    /// The baseline vectors `p_{i+1} − p_i`, m.
    pub fn baselines_m(&self) -> &[Vec3] {
        &self.baselines_m
    }

    /// The gradient of pair `pair` (0-based) from the two fields; `pair` must be `< pairs()`.
    #[inline]
    fn pair_gradient(&self, pair: usize, lower: &Vec3, upper: &Vec3) -> Vec3 {
        let k = self.inverse_lengths[pair];
        [
            (upper[0] - lower[0]) * k,
            (upper[1] - lower[1]) * k,
            (upper[2] - lower[2]) * k,
        ]
    }

    /// Gradients of all consecutive pairs at one epoch; `fields_nt` holds one vector per probe
    /// (common frame, nT).
    pub fn gradients(&self, fields_nt: &[Vec3]) -> Result<Vec<Gradient>> {
        if fields_nt.len() != self.probes() {
            return Err(AlignError::BufferShape {
                name: "fields_nt",
                len: fields_nt.len(),
                expected: self.probes(),
            });
        }
        Ok((0..self.pairs())
            .map(|i| Gradient {
                pair: [i, i + 1],
                baseline_m: self.baselines_m[i],
                baseline_length_m: 1.0 / self.inverse_lengths[i],
                gradient_nt_per_m: self.pair_gradient(i, &fields_nt[i], &fields_nt[i + 1]),
            })
            .collect())
    }

    /// Batch gradients over many epochs into caller buffers, no allocation.
    ///
    /// `fields_by_probe[i][k]`: probe i's field (common frame, nT) at epoch k, all probes the same
    /// length n. `out_by_pair[p][k]` receives the gradient of pair (p, p+1) at epoch k, nT/m; there
    /// must be `pairs()` output slices of length n.
    pub fn gradients_into(
        &self,
        fields_by_probe: &[&[Vec3]],
        out_by_pair: &mut [&mut [Vec3]],
    ) -> Result<()> {
        let n = self.check_fields(fields_by_probe)?;
        if out_by_pair.len() != self.pairs() {
            return Err(AlignError::BufferShape {
                name: "out_by_pair",
                len: out_by_pair.len(),
                expected: self.pairs(),
            });
        }
        if let Some(bad) = out_by_pair.iter().find(|o| o.len() != n) {
            return Err(AlignError::BufferShape {
                name: "out_by_pair[_]",
                len: bad.len(),
                expected: n,
            });
        }
        for (p, out) in out_by_pair.iter_mut().enumerate() {
            let k = self.inverse_lengths[p];
            for ((o, lo), up) in out
                .iter_mut()
                .zip(fields_by_probe[p])
                .zip(fields_by_probe[p + 1])
            {
                *o = [
                    (up[0] - lo[0]) * k,
                    (up[1] - lo[1]) * k,
                    (up[2] - lo[2]) * k,
                ];
            }
        }
        Ok(())
    }

    /// Statistics of `|g|` per pair over the epochs, for fields already in the common frame.
    pub fn gradient_stats(&self, fields_by_probe: &[&[Vec3]]) -> Result<Vec<GradientStats>> {
        let identities = vec![crate::rotation::IDENTITY; self.probes()];
        self.check_fields(fields_by_probe)?;
        Ok(self.stats_rotated(fields_by_probe, &identities))
    }

    fn check_fields(&self, fields_by_probe: &[&[Vec3]]) -> Result<usize> {
        if fields_by_probe.len() != self.probes() {
            return Err(AlignError::BufferShape {
                name: "fields_by_probe",
                len: fields_by_probe.len(),
                expected: self.probes(),
            });
        }
        // In bounds: a `Baselines` has at least two probes, and the length was just checked.
        let n = fields_by_probe[0].len();
        if let Some(bad) = fields_by_probe.iter().find(|f| f.len() != n) {
            return Err(AlignError::BufferShape {
                name: "fields_by_probe[_]",
                len: bad.len(),
                expected: n,
            });
        }
        Ok(n)
    }

    /// Per-pair statistics of `|(R_{i+1} b_{i+1} − R_i b_i) / L|` (shapes already checked).
    fn stats_rotated(&self, fields_by_probe: &[&[Vec3]], rotations: &[Mat3]) -> Vec<GradientStats> {
        (0..self.pairs())
            .map(|p| {
                let (rl, ru) = (&rotations[p], &rotations[p + 1]);
                let norms =
                    fields_by_probe[p]
                        .iter()
                        .zip(fields_by_probe[p + 1])
                        .map(|(lo, up)| {
                            let g = self.pair_gradient(
                                p,
                                &crate::rotation::apply(rl, lo),
                                &crate::rotation::apply(ru, up),
                            );
                            (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
                        });
                let s = DifferenceStats::of_norms(norms);
                GradientStats {
                    pair: [p, p + 1],
                    baseline_length_m: 1.0 / self.inverse_lengths[p],
                    rms_nt_per_m: s.rms_nt,
                    max_nt_per_m: s.max_nt,
                }
            })
            .collect()
    }
}

/// Gradients of consecutive pairs (i, i+1) at one epoch: `(B_{i+1} − B_i) / |p_{i+1} − p_i|`, nT/m.
///
/// `positions_m` and `fields_nt` hold one entry per probe, in order along the bar, in the common frame.
/// Refuses mismatched lengths, fewer than two probes, non-finite positions and coincident probes.
pub fn gradients(positions_m: &[Vec3], fields_nt: &[Vec3]) -> Result<Vec<Gradient>> {
    Baselines::new(positions_m)?.gradients(fields_nt)
}

/// RMS and maximum of the gradient magnitude `|g|` of one pair over the epochs, nT/m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GradientStats {
    /// The probes `[i, i + 1]`.
    pub pair: [usize; 2],
    /// `|p_{i+1} − p_i|`, m.
    pub baseline_length_m: f64,
    /// `√(mean |g|²)`, nT/m.
    pub rms_nt_per_m: f64,
    /// `max |g|`, nT/m.
    pub max_nt_per_m: f64,
}

/// The gradient along the bar of one pair before and after alignment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GradientComparison {
    /// Using each probe's calibrated vectors in its own frame (what an unaligned gradiometer reports).
    pub before: GradientStats,
    /// After rotating every probe into the common frame.
    pub after: GradientStats,
}

/// The gradient along the bar before and after alignment, per consecutive pair.
///
/// For a uniform-field calibration session the true gradient is ~0: `before` shows what the
/// mounting rotations cost (≈ |B| × angle / L) and `after` should sit at the noise level
/// (≈ √2 · √3 σ / L). `probes[i][k]` are the calibrated vectors of [`crate::align`]'s input.
pub fn gradient_stats(
    positions_m: &[Vec3],
    probes: &[&[Vec3]],
    alignment: &Alignment,
) -> Result<Vec<GradientComparison>> {
    let baselines = Baselines::new(positions_m)?;
    baselines.check_fields(probes)?;
    if alignment.rotations.len() != baselines.probes() {
        return Err(AlignError::BufferShape {
            name: "alignment.rotations",
            len: alignment.rotations.len(),
            expected: baselines.probes(),
        });
    }
    let identities = vec![crate::rotation::IDENTITY; baselines.probes()];
    let before = baselines.stats_rotated(probes, &identities);
    let after = baselines.stats_rotated(probes, &alignment.rotations);
    Ok(before
        .into_iter()
        .zip(after)
        .map(|(before, after)| GradientComparison { before, after })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_field_gradient_is_recovered() {
        // B(p) = B0 + G p, nT and nT/m.
        let g = [[12.0, -3.0, 0.5], [-3.0, 7.0, 2.0], [0.5, 2.0, -19.0]];
        let b0 = [20000.0, -3000.0, 45000.0];
        let pos = [
            [0.0, 0.0, 0.0],
            [0.31, 0.02, -0.01],
            [0.64, 0.0, 0.03],
            [1.0, -0.02, 0.0],
        ];
        let fields: Vec<Vec3> = pos
            .iter()
            .map(|p| {
                let gp = fluxcal_model::linalg::mat_vec(&g, p);
                [b0[0] + gp[0], b0[1] + gp[1], b0[2] + gp[2]]
            })
            .collect();
        let grads = gradients(&pos, &fields).unwrap();
        assert_eq!(grads.len(), 3);
        for gr in &grads {
            let [i, j] = gr.pair;
            assert_eq!(j, i + 1);
            let d = gr.baseline_m;
            let l = gr.baseline_length_m;
            let expect = fluxcal_model::linalg::mat_vec(&g, &[d[0] / l, d[1] / l, d[2] / l]);
            for c in 0..3 {
                // Differences of ~5e4 nT values: the rounding of B is 7e-12 nT, over L ≈ 0.3 m.
                assert!(
                    (gr.gradient_nt_per_m[c] - expect[c]).abs() < 1e-10,
                    "{gr:?} vs {expect:?}"
                );
            }
        }
    }

    #[test]
    fn bad_positions_are_refused() {
        assert!(Baselines::new(&[[0.0; 3]]).is_err());
        assert!(Baselines::new(&[[0.0; 3], [0.0; 3]]).is_err());
        assert!(Baselines::new(&[[0.0; 3], [f64::NAN, 0.0, 0.0]]).is_err());
        assert!(gradients(&[[0.0; 3], [1.0, 0.0, 0.0]], &[[0.0; 3]]).is_err());
    }

    #[test]
    #[allow(clippy::float_cmp)] // the batch and single-epoch paths do the same arithmetic: bit-equal
    fn batch_matches_single_epoch_and_checks_shapes() {
        let pos = [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let b = Baselines::new(&pos).unwrap();
        let p0: Vec<Vec3> = (0..5).map(|k| [k as f64, 1.0, 2.0]).collect();
        let p1: Vec<Vec3> = (0..5).map(|k| [k as f64 * 2.0, 1.5, 2.0]).collect();
        let p2: Vec<Vec3> = (0..5).map(|k| [k as f64 * 3.0, 1.0, -2.0]).collect();
        let fields: [&[Vec3]; 3] = [&p0, &p1, &p2];
        let mut o0 = vec![[0.0; 3]; 5];
        let mut o1 = vec![[0.0; 3]; 5];
        {
            let mut outs: [&mut [Vec3]; 2] = [&mut o0, &mut o1];
            b.gradients_into(&fields, &mut outs).unwrap();
        }
        for k in 0..5 {
            let single = b.gradients(&[p0[k], p1[k], p2[k]]).unwrap();
            assert_eq!(single[0].gradient_nt_per_m, o0[k]);
            assert_eq!(single[1].gradient_nt_per_m, o1[k]);
        }
        let mut short = vec![[0.0; 3]; 4];
        let mut outs: [&mut [Vec3]; 2] = [&mut o0, &mut short];
        assert!(b.gradients_into(&fields, &mut outs).is_err());
        let mut outs: [&mut [Vec3]; 1] = [&mut o0];
        assert!(b.gradients_into(&fields, &mut outs).is_err());
        assert!(b.gradients_into(&fields[..2], &mut []).is_err());
        let stats = b.gradient_stats(&fields).unwrap();
        assert_eq!(stats.len(), 2);
    }
}

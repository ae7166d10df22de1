//! A block bootstrap over time for the σ of the rotations of a synchronous (every-sample)
//! alignment, and the spread of replicate rotations about the estimate.
//!
//! Neighbouring samples share noise (a scalar reference at ~1 Hz interpolated to 25 Hz vector
//! samples couples every sample of one reference interval to the same two epochs), so samples
//! cannot be drawn one by one. The rows are cut into contiguous blocks longer than that
//! correlation time; a replicate draws as many blocks as there are, with replacement, and keeps
//! their rows in the order drawn. The caller refits whatever depends on the rows (each probe's
//! calibration, then the alignment) — this crate does not know how a calibration is solved — and
//! [`rotation_spread`] turns the replicate rotations into a covariance per probe.
//!
//! Replicate `b` draws from a generator seeded by `(seed, b)` alone ([`SplitMix64`]), so the
//! result does not depend on the order in which replicates run or on the number of threads.

use std::ops::Range;

use fluxcal_model::Mat3;
use fluxcal_model::linalg::{mat_mul, transpose};

use crate::rotation::rotation_vector;

/// Contiguous blocks of rows, one per run of equal consecutive `labels` (for example reference
/// epochs' cluster ids), merged `per_block` runs at a time. Covers `0..labels.len()` in order.
pub fn blocks_from_labels(labels: &[u32], per_block: usize) -> Vec<Range<usize>> {
    let per_block = per_block.max(1);
    let mut runs = Vec::new();
    let mut start = 0;
    for i in 1..=labels.len() {
        if i == labels.len() || labels[i] != labels[i - 1] {
            runs.push(start..i);
            start = i;
        }
    }
    runs.chunks(per_block)
        .filter_map(|c| Some(c.first()?.start..c.last()?.end))
        .collect()
}

/// The rows of replicate `replicate`: `blocks.len()` blocks drawn with replacement, their rows
/// concatenated in the order drawn.
pub fn resample_blocks(blocks: &[Range<usize>], seed: u64, replicate: u64) -> Vec<usize> {
    let mut rng = SplitMix64::new(seed, replicate);
    let mut rows = Vec::with_capacity(blocks.last().map_or(0, |b| b.end));
    for _ in 0..blocks.len() {
        rows.extend(blocks[rng.below(blocks.len())].clone());
    }
    rows
}

/// The spread of bootstrap rotations about their estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct RotationSpread {
    /// Replicates that produced rotations (failed ones are left out).
    pub used: usize,
    /// Per probe, `Σ_b δ_b δ_bᵀ / used` with `δ_b = rotation_vector(R_b R̂ᵀ)`, rad², common frame
    /// (zero for the reference probe).
    pub covariance: Vec<Mat3>,
    /// Per probe, `√tr covariance`, rad.
    pub sigma_rad: Vec<f64>,
}

/// The covariance of each probe's rotation from bootstrap replicates (`None`: a failed
/// replicate), about the full-data estimate `centre`. `None` when no replicate succeeded.
pub fn rotation_spread(
    centre: &[Mat3],
    replicates: &[Option<Vec<Mat3>>],
    reference: usize,
) -> Option<RotationSpread> {
    let mut sums = vec![[[0.0; 3]; 3]; centre.len()];
    let mut used = 0usize;
    for rotations in replicates.iter().flatten() {
        used += 1;
        for ((sum, r), c) in sums.iter_mut().zip(rotations).zip(centre) {
            let d = rotation_vector(&mat_mul(r, &transpose(c)));
            for (a, row) in sum.iter_mut().enumerate() {
                for (b, x) in row.iter_mut().enumerate() {
                    *x += d[a] * d[b];
                }
            }
        }
    }
    if used == 0 {
        return None;
    }
    let covariance: Vec<Mat3> = sums
        .iter()
        .enumerate()
        .map(|(i, s)| {
            if i == reference {
                [[0.0; 3]; 3]
            } else {
                s.map(|row| row.map(|x| x / used as f64))
            }
        })
        .collect();
    let sigma_rad = covariance
        .iter()
        .map(|c| (c[0][0] + c[1][1] + c[2][2]).max(0.0).sqrt())
        .collect();
    Some(RotationSpread {
        used,
        covariance,
        sigma_rad,
    })
}

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny, fixed generator, so bootstrap draws do not
/// depend on any crate's version. `new(seed, stream)` gives independent streams per replicate.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// The generator of stream `stream` (a replicate's index) under `seed`.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut g = SplitMix64(seed ^ 0x6A09_E667_F3BC_C909);
        let s = g.next_u64() ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        SplitMix64(s)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`), by the multiply-shift method (bias below 2⁻⁶⁴ · n).
    pub fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::axis_angle_to_matrix;

    #[test]
    fn blocks_follow_the_labels() {
        let labels = [0, 0, 1, 1, 1, 2, 4, 4];
        assert_eq!(blocks_from_labels(&labels, 1), vec![0..2, 2..5, 5..6, 6..8]);
        assert_eq!(blocks_from_labels(&labels, 2), vec![0..5, 5..8]);
        assert_eq!(
            blocks_from_labels(&labels, 0),
            blocks_from_labels(&labels, 1)
        );
        assert!(blocks_from_labels(&[], 3).is_empty());
    }

    #[test]
    fn replicates_are_whole_blocks_and_reproducible() {
        let blocks = blocks_from_labels(&[0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3], 1);
        let a = resample_blocks(&blocks, 7, 3);
        assert_eq!(a, resample_blocks(&blocks, 7, 3));
        assert_ne!(a, resample_blocks(&blocks, 7, 4));
        assert_eq!(a.len(), 12);
        for chunk in a.chunks(3) {
            assert_eq!(chunk[0] % 3, 0);
            assert_eq!(chunk, &[chunk[0], chunk[0] + 1, chunk[0] + 2]);
        }
        // Over many replicates every block is drawn about equally often.
        let mut counts = [0usize; 4];
        for b in 0..4000 {
            for chunk in resample_blocks(&blocks, 1, b).chunks(3) {
                counts[chunk[0] / 3] += 1;
            }
        }
        assert!(
            counts.iter().all(|&c| (3700..4300).contains(&c)),
            "{counts:?}"
        );
    }

    #[test]
    fn spread_of_known_rotations() {
        let centre = vec![
            crate::IDENTITY,
            axis_angle_to_matrix(&[0.0, 0.0, 1.0], 0.01),
        ];
        let turn = |a: f64| mat_mul(&axis_angle_to_matrix(&[1.0, 0.0, 0.0], a), &centre[1]);
        let replicates = vec![
            Some(vec![crate::IDENTITY, turn(2e-5)]),
            None,
            Some(vec![crate::IDENTITY, turn(-2e-5)]),
        ];
        let s = rotation_spread(&centre, &replicates, 0).unwrap();
        assert_eq!(s.used, 2);
        assert!((s.sigma_rad[1] - 2e-5).abs() < 1e-12, "{:?}", s.sigma_rad);
        assert!((s.covariance[1][0][0] - 4e-10).abs() < 1e-16);
        assert!(s.sigma_rad[0].abs() < f64::MIN_POSITIVE);
        assert!(rotation_spread(&centre, &[None], 0).is_none());
    }
}

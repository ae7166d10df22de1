//! The agreement check of `fluxcal apply`: after calibration and alignment, the probes of a
//! gradiometer measure nearly the same vector.
//!
//! The field differs between probes by gradient × baseline — tens of nT over a metre in a survey,
//! rarely thousands near a strong source — so the corrected vectors of two probes differ by
//! |ΔB|/|B| ≈ 10⁻⁴–10⁻², while an axis swapped or inverted after calibration (a wiring mistake, a
//! wrong column mapping in the survey's session file) makes |ΔB| comparable to |B| for most
//! attitudes. [`AgreementCheck`] takes, for each probe, the median over the first
//! [`AGREEMENT_WINDOW`] epochs of `|B_p − B_ref| / |B_ref|` against the reference probe, and refuses
//! a probe above [`DISAGREEMENT_BAR`]; it then tries the 48 signed permutations of the probe's
//! raw axes on a sample of the epochs and names the one that brings it into agreement. `apply`
//! judges each later window of the survey the same way (a probe that failed during it), without
//! the rewiring.

use fluxcal_align::SignedPermutation;
use fluxcal_model::linalg::mat_vec;
use fluxcal_model::{Correction, Vec3};

/// A probe whose median relative disagreement with the reference probe exceeds this (a fraction of
/// |B|) is refused. A difference of 50 nT over the baseline in 50 000 nT is 0.1 %, 5 000 nT (a
/// strong source) 10 %; an axis swapped or inverted gives 60–181 % (the tests of this module;
/// 86 % and 128 % on the simulated lab session, whose probes wired right agree within 10⁻⁵).
pub const DISAGREEMENT_BAR: f64 = 0.2;

/// Epochs the median is taken over: the first of the survey, then each later window (at most this
/// many).
pub const AGREEMENT_WINDOW: usize = 65_536;

/// Epochs kept (raw and corrected) to look for the rewiring of a refused probe.
const FIX_SAMPLE: usize = 2_048;

/// A rewiring must bring the median at least this many times lower to be proposed.
const FIX_GAIN: f64 = 3.0;

/// The median over the epochs of `|probe − reference| / |reference|` (NaN when no epoch has a
/// finite, non-zero reference field).
pub fn median_disagreement(probe: &[Vec3], reference: &[Vec3]) -> f64 {
    let mut ratios: Vec<f64> = probe
        .iter()
        .zip(reference)
        .filter_map(|(p, r)| ratio(p, r).map(f64::from))
        .collect();
    fluxcal_model::median(&mut ratios)
}

fn ratio(p: &Vec3, r: &Vec3) -> Option<f32> {
    let d = (p[0] - r[0]).powi(2) + (p[1] - r[1]).powi(2) + (p[2] - r[2]).powi(2);
    let b = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let q = (d / b).sqrt();
    (b > 0.0 && q.is_finite()).then_some(q as f32)
}

/// One probe's verdict.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbeAgreement {
    /// The probe (index among the survey's probes).
    pub probe: usize,
    /// The probe it was compared with.
    pub against: usize,
    /// Median of `|B_probe − B_against| / |B_against|` over the epochs.
    pub median_ratio: f64,
    /// Epochs the median was taken over.
    pub epochs: usize,
}

impl ProbeAgreement {
    /// Whether the probe disagrees beyond [`DISAGREEMENT_BAR`].
    pub fn refused(&self) -> bool {
        self.median_ratio > DISAGREEMENT_BAR
    }
}

/// The signed permutation of a probe's raw axes that brings it into agreement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rewiring {
    /// Axis `k` of the fixed probe reads `sign × wired axis source[k]`.
    pub fix: SignedPermutation,
    /// The median disagreement so rewired.
    pub median_ratio: f64,
}

/// Among the 47 signed permutations `P` other than the identity, the one for which the probe's
/// correction of `P · raw` agrees best with `reference` (corrected, same epochs), when it brings
/// the median disagreement below [`DISAGREEMENT_BAR`] and at least 3× below `as_wired`.
pub fn find_rewiring(
    correction: &Correction,
    raw: &[Vec3],
    reference: &[Vec3],
    as_wired: f64,
) -> Option<Rewiring> {
    let mut fixed = vec![[0.0; 3]; raw.len()];
    SignedPermutation::all()
        .into_iter()
        .filter(|p| !p.is_identity())
        .map(|fix| {
            let m = fix.matrix();
            for (f, r) in fixed.iter_mut().zip(raw) {
                *f = correction.apply(&mat_vec(&m, r));
            }
            Rewiring {
                fix,
                median_ratio: median_disagreement(&fixed, reference),
            }
        })
        .filter(|r| r.median_ratio.is_finite())
        .min_by(|a, b| a.median_ratio.total_cmp(&b.median_ratio))
        .filter(|r| r.median_ratio <= DISAGREEMENT_BAR && r.median_ratio * FIX_GAIN < as_wired)
}

/// The streaming statistic: fed chunk by chunk ([`AgreementCheck::add`]) until
/// [`AGREEMENT_WINDOW`] epochs are in, then judged ([`AgreementCheck::verdicts`]). Memory: one
/// `f32` per checked probe and epoch of the window, and 2 048 raw and corrected vectors
/// per probe.
#[derive(Clone, Debug)]
pub struct AgreementCheck {
    reference: usize,
    checked: Vec<usize>,
    ratios: Vec<Vec<f32>>,
    epochs: usize,
    raw: Vec<Vec<Vec3>>,
    corrected: Vec<Vec<Vec3>>,
}

impl AgreementCheck {
    /// Compares each probe of `checked` with probe `reference` (indices among `probes` probes).
    pub fn new(probes: usize, reference: usize, checked: Vec<usize>) -> Self {
        AgreementCheck {
            reference,
            ratios: vec![Vec::new(); checked.len()],
            checked,
            epochs: 0,
            raw: vec![Vec::new(); probes],
            corrected: vec![Vec::new(); probes],
        }
    }

    /// The reference probe.
    pub fn reference(&self) -> usize {
        self.reference
    }

    /// Epochs taken in so far.
    pub fn epochs(&self) -> usize {
        self.epochs
    }

    /// Whether the window is full.
    pub fn is_full(&self) -> bool {
        self.epochs >= AGREEMENT_WINDOW
    }

    /// Takes in one chunk's epochs from `from` on: `raw[probe]` the readings as read,
    /// `corrected[probe]` their correction (same epochs); only up to the window's end. Returns
    /// how many epochs it took (the rest belongs to the next window).
    pub fn add<R: AsRef<[Vec3]>, C: AsRef<[Vec3]>>(
        &mut self,
        raw: &[R],
        corrected: &[C],
        from: usize,
    ) -> usize {
        let rows = corrected.first().map_or(0, |c| c.as_ref().len());
        let take = rows
            .saturating_sub(from)
            .min(AGREEMENT_WINDOW.saturating_sub(self.epochs));
        if take == 0 {
            return 0;
        }
        let span = from..from + take;
        let Some(reference) = corrected
            .get(self.reference)
            .map(|c| &c.as_ref()[span.clone()])
        else {
            return 0;
        };
        for (ratios, &probe) in self.ratios.iter_mut().zip(&self.checked) {
            let Some(p) = corrected.get(probe) else {
                continue;
            };
            ratios.extend(
                p.as_ref()[span.clone()]
                    .iter()
                    .zip(reference)
                    .filter_map(|(p, r)| ratio(p, r)),
            );
        }
        let keep = take.min(FIX_SAMPLE.saturating_sub(self.epochs));
        if keep > 0 {
            for (out, r) in self.raw.iter_mut().zip(raw) {
                out.extend_from_slice(&r.as_ref()[from..from + keep]);
            }
            for (out, c) in self.corrected.iter_mut().zip(corrected) {
                out.extend_from_slice(&c.as_ref()[from..from + keep]);
            }
        }
        self.epochs += take;
        take
    }

    /// Each checked probe against the reference probe, over the epochs taken in.
    pub fn verdicts(&self) -> Vec<ProbeAgreement> {
        self.checked
            .iter()
            .zip(&self.ratios)
            .filter(|(_, r)| !r.is_empty())
            .map(|(&probe, r)| {
                let mut values: Vec<f64> = r.iter().map(|&x| f64::from(x)).collect();
                ProbeAgreement {
                    probe,
                    against: self.reference,
                    median_ratio: fluxcal_model::median(&mut values),
                    epochs: r.len(),
                }
            })
            .collect()
    }

    /// The probe to name, with the rewiring that fixes it if one does (`correctors[probe]` its
    /// correction; an empty `correctors` looks for none): the first refused probe, or the
    /// reference probe itself when every other probe (two or more) is refused and the first two
    /// of them agree with each other. `None` when every probe agrees.
    pub fn fault(&self, correctors: &[Correction]) -> Option<(ProbeAgreement, Option<Rewiring>)> {
        let verdicts = self.verdicts();
        let refused: Vec<&ProbeAgreement> = verdicts.iter().filter(|v| v.refused()).collect();
        let first = **refused.first()?;
        let blame = if refused.len() >= 2 && refused.len() == verdicts.len() {
            let (a, b) = (refused[0].probe, refused[1].probe);
            let agree = median_disagreement(&self.corrected[b], &self.corrected[a]);
            (agree <= DISAGREEMENT_BAR).then(|| ProbeAgreement {
                probe: self.reference,
                against: a,
                median_ratio: median_disagreement(
                    &self.corrected[self.reference],
                    &self.corrected[a],
                ),
                epochs: self.corrected[a].len(),
            })
        } else {
            None
        }
        .unwrap_or(first);
        let rewiring = correctors.get(blame.probe).and_then(|c| {
            let as_wired =
                median_disagreement(&self.corrected[blame.probe], &self.corrected[blame.against]);
            find_rewiring(
                c,
                &self.raw[blame.probe],
                &self.corrected[blame.against],
                as_wired,
            )
        });
        Some((blame, rewiring))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fluxcal_model::{ErrorModel, Rotation};

    /// Unit vectors spread over the sphere (a golden spiral), times `f` nT.
    fn attitudes(n: usize, f: f64) -> Vec<Vec3> {
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..n)
            .map(|k| {
                let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
                let r = (1.0 - z * z).sqrt();
                let phi = golden * k as f64;
                [f * r * phi.cos(), f * r * phi.sin(), f * z]
            })
            .collect()
    }

    /// The statistic's margins: probes 1 m apart in a 50 000 nT field with a 50 nT/m gradient
    /// (a survey) and a 5 000 nT/m one (a strong source), and the same probe with x and y swapped
    /// or one axis inverted, over attitudes spread on the sphere and over a level survey
    /// (inclination 65°, headings all round).
    #[test]
    fn aligned_probes_agree_and_a_swapped_or_inverted_axis_does_not() {
        let f = 50_000.0;
        let sphere = attitudes(4_000, f);
        let (inc, h) = (65f64.to_radians(), f * 65f64.to_radians().cos());
        let level: Vec<Vec3> = (0..4_000)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / 4_000.0;
                [h * a.cos(), h * a.sin(), f * inc.sin()]
            })
            .collect();
        for (name, field) in [("sphere", &sphere), ("level", &level)] {
            // Gradient: a fixed difference of `g` nT along a direction not the field's.
            let shifted = |g: f64| -> Vec<Vec3> {
                field
                    .iter()
                    .map(|b| [b[0] + 0.6 * g, b[1] - 0.48 * g, b[2] + 0.64 * g])
                    .collect()
            };
            let survey = median_disagreement(&shifted(50.0), field);
            let strong = median_disagreement(&shifted(5_000.0), field);
            let swapped: Vec<Vec3> = field.iter().map(|b| [b[1], b[0], b[2]]).collect();
            let inverted: Vec<Vec3> = field.iter().map(|b| [-b[0], b[1], b[2]]).collect();
            let inverted_z: Vec<Vec3> = field.iter().map(|b| [b[0], b[1], -b[2]]).collect();
            let (swapped, inverted, inverted_z) = (
                median_disagreement(&swapped, field),
                median_disagreement(&inverted, field),
                median_disagreement(&inverted_z, field),
            );
            println!(
                "{name}: 50 nT/m {:.4} %, 5000 nT/m {:.2} %; x/y swapped {:.0} %, x inverted {:.0} %, z inverted {:.0} %",
                100.0 * survey,
                100.0 * strong,
                100.0 * swapped,
                100.0 * inverted,
                100.0 * inverted_z
            );
            assert!(survey < DISAGREEMENT_BAR / 100.0, "{name}: {survey}");
            assert!(strong < DISAGREEMENT_BAR / 1.5, "{name}: {strong}");
            for miswired in [swapped, inverted, inverted_z] {
                assert!(miswired > 2.0 * DISAGREEMENT_BAR, "{name}: {miswired}");
            }
        }
    }

    /// A probe with its own errors whose survey columns are x/y swapped: refused, and the swap is
    /// found among the 48 rewirings; wired right it passes.
    #[test]
    fn the_rewiring_that_undoes_a_swap_is_found() {
        let field = attitudes(3_000, 48_000.0);
        let model = ErrorModel {
            scale: [1.004, 0.997, 1.002],
            theta: [0.01, -0.02, 0.004],
            offset: [120.0, -40.0, 25.0],
        };
        let mounting = Rotation::from_rotation_vector(&[0.01, -0.02, 0.015]);
        let correction = Correction::of_model(&model).then_rotate(&mounting);
        let raw: Vec<Vec3> = field
            .iter()
            .map(|b| model.measure(&mounting.inverse().apply(b)))
            .collect();
        let identity = Correction::of_model(&ErrorModel {
            scale: [1.0; 3],
            theta: [0.0; 3],
            offset: [0.0; 3],
        });
        let run = |raw: &[Vec3]| {
            let corrected: Vec<Vec3> = raw.iter().map(|r| correction.apply(r)).collect();
            let mut check = AgreementCheck::new(2, 0, vec![1]);
            // In chunks of 1 000, to exercise the window across chunks.
            for (k, chunk) in corrected.chunks(1_000).enumerate() {
                let reference = &field[k * 1_000..k * 1_000 + chunk.len()];
                let raws = [reference, &raw[k * 1_000..k * 1_000 + chunk.len()]];
                check.add(&raws, &[reference, chunk], 0);
            }
            assert_eq!(check.epochs(), 3_000);
            check.fault(&[identity, correction])
        };
        assert_eq!(run(&raw), None);
        let swapped: Vec<Vec3> = raw.iter().map(|r| [r[1], r[0], r[2]]).collect();
        let (blame, rewiring) = run(&swapped).expect("refused");
        assert_eq!((blame.probe, blame.against), (1, 0));
        assert!(blame.median_ratio > 0.5, "{blame:?}");
        let rewiring = rewiring.expect("a rewiring");
        assert_eq!(rewiring.fix.fault(), "x and y swapped");
        assert!(rewiring.median_ratio < 1e-6, "{rewiring:?}");
        let inverted: Vec<Vec3> = raw.iter().map(|r| [r[0], r[1], -r[2]]).collect();
        let (_, rewiring) = run(&inverted).expect("refused");
        assert_eq!(rewiring.expect("a rewiring").fix.fault(), "z inverted");
    }
}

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
//!
//! A wrong alignment (transposed, or another mounting's) is a small rotation: it turns one
//! probe's field by twice the mounting angle, a few per cent of |B|, well under that bar. It
//! changes no magnitude, which a field difference between the probes always does as much as it
//! changes a direction. So each epoch's difference is also split into its part along the
//! reference field and its part across it: a probe is refused as *turned* when the median part
//! across exceeds [`TURN_BAR`] of |B| and [`TURN_GAIN`] times the median part along, the survey's
//! own inter-probe difference.

use fluxcal_align::SignedPermutation;
use fluxcal_model::linalg::mat_vec;
use fluxcal_model::{Correction, Vec3};

/// A probe whose median relative disagreement with the reference probe exceeds this (a fraction of
/// |B|) is refused. A difference of 50 nT over the baseline in 50 000 nT is 0.1 %, 5 000 nT (a
/// strong source) 10 %; an axis swapped or inverted gives 60–181 % (the tests of this module;
/// 86 % and 128 % on the simulated lab session, whose probes wired right agree within 10⁻⁵).
pub const DISAGREEMENT_BAR: f64 = 0.2;

/// A probe whose field differs in direction from the reference probe's by a median of more than
/// this (rad: the part of `B_p − B_ref` across `B_ref`, as a fraction of |B_ref|), and by more than
/// [`TURN_GAIN`] times the part along it, is refused as turned. 0.002 rad is 0.11°, 100 nT across
/// a 50 000 nT field. Measured in the tests of this module: a transposed alignment of probes
/// mounted 0.1° apart gives 0.0028–0.0030, 0.5° apart 0.014–0.015; a correct alignment left
/// 10⁻⁵ rad off gives 10⁻⁵, 100 nT of noise per axis (a MEMS probe) 0.0015; a gradient's
/// difference can cross the bar (5 000 nT/m over 1 m: 0.08), but has a part along the field
/// 0.6× its part across, far from [`TURN_GAIN`].
pub const TURN_BAR: f64 = 0.002;

/// How many times the median part of the difference across the field must exceed the part along
/// it for a turn: a gradient's difference, and noise, have both parts of the same order (ratios of
/// the medians 1.4–1.8 in the tests of this module), a rotation's has almost none along (130–700).
/// A gradient that stays across the field over a whole window (a constant heading, a difference
/// of more than 100 nT between the probes in the median) would be taken for a turn:
/// `apply --allow-disagreement` is the way out.
pub const TURN_GAIN: f64 = 10.0;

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
    split(p, r).map(|s| s.whole)
}

/// One epoch's difference `p − r` as fractions of |r|: whole, along `r` and across it.
#[derive(Clone, Copy, Debug)]
struct Split {
    whole: f32,
    along: f32,
    across: f32,
}

fn split(p: &Vec3, r: &Vec3) -> Option<Split> {
    let d = [p[0] - r[0], p[1] - r[1], p[2] - r[2]];
    let b2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let along = (d[0] * r[0] + d[1] * r[1] + d[2] * r[2]) / b2;
    let across2 = (d2 / b2 - along * along).max(0.0);
    let whole = (d2 / b2).sqrt();
    (b2 > 0.0 && whole.is_finite()).then_some(Split {
        whole: whole as f32,
        along: along.abs() as f32,
        across: across2.sqrt() as f32,
    })
}

/// The verdict of `probe` against `reference` over the same epochs.
fn compare(probe: &[Vec3], reference: &[Vec3], indices: (usize, usize)) -> ProbeAgreement {
    let splits: Vec<Split> = probe
        .iter()
        .zip(reference)
        .filter_map(|(p, r)| split(p, r))
        .collect();
    verdict(&splits, indices)
}

fn verdict(splits: &[Split], (probe, against): (usize, usize)) -> ProbeAgreement {
    let median_of = |part: fn(&Split) -> f32| {
        let mut values: Vec<f64> = splits.iter().map(|s| f64::from(part(s))).collect();
        fluxcal_model::median(&mut values)
    };
    ProbeAgreement {
        probe,
        against,
        median_ratio: median_of(|s| s.whole),
        median_along: median_of(|s| s.along),
        median_across: median_of(|s| s.across),
        epochs: splits.len(),
    }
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
    /// Median of the part of `B_probe − B_against` along `B_against`, as a fraction of its
    /// magnitude (the magnitudes' relative difference).
    pub median_along: f64,
    /// Median of the part across `B_against`, as a fraction of its magnitude (≈ the angle
    /// between the two fields, rad).
    pub median_across: f64,
    /// Epochs the medians were taken over.
    pub epochs: usize,
}

impl ProbeAgreement {
    /// Whether the probe disagrees beyond [`DISAGREEMENT_BAR`], or is [`turned`](Self::turned).
    pub fn refused(&self) -> bool {
        self.median_ratio > DISAGREEMENT_BAR || self.turned()
    }

    /// Whether the probe's field is turned from the reference's with their magnitudes agreeing:
    /// across the field beyond [`TURN_BAR`] and [`TURN_GAIN`] times the part along it.
    pub fn turned(&self) -> bool {
        self.median_ratio <= DISAGREEMENT_BAR
            && self.median_across > TURN_BAR
            && self.median_across > TURN_GAIN * self.median_along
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
/// [`AGREEMENT_WINDOW`] epochs are in, then judged ([`AgreementCheck::verdicts`]). Memory: three
/// `f32` per checked probe and epoch of the window, and 2 048 raw and corrected vectors
/// per probe.
#[derive(Clone, Debug)]
pub struct AgreementCheck {
    reference: usize,
    checked: Vec<usize>,
    splits: Vec<Vec<Split>>,
    epochs: usize,
    raw: Vec<Vec<Vec3>>,
    corrected: Vec<Vec<Vec3>>,
}

impl AgreementCheck {
    /// Compares each probe of `checked` with probe `reference` (indices among `probes` probes).
    pub fn new(probes: usize, reference: usize, checked: Vec<usize>) -> Self {
        AgreementCheck {
            reference,
            splits: vec![Vec::new(); checked.len()],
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
        for (splits, &probe) in self.splits.iter_mut().zip(&self.checked) {
            let Some(p) = corrected.get(probe) else {
                continue;
            };
            splits.extend(
                p.as_ref()[span.clone()]
                    .iter()
                    .zip(reference)
                    .filter_map(|(p, r)| split(p, r)),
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
            .zip(&self.splits)
            .filter(|(_, s)| !s.is_empty())
            .map(|(&probe, s)| verdict(s, (probe, self.reference)))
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
            let agree = !compare(&self.corrected[b], &self.corrected[a], (b, a)).refused();
            agree.then(|| {
                compare(
                    &self.corrected[self.reference],
                    &self.corrected[a],
                    (self.reference, a),
                )
            })
        } else {
            None
        }
        .unwrap_or(first);
        // A turn is not undone by rewiring the axes (each rewiring turns by 90° or more).
        let correctors = if blame.turned() { &[] } else { correctors };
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

    /// 4 000 attitudes in a 50 000 nT field spread on the sphere, and a level survey's
    /// (inclination 65°, headings all round).
    fn sphere_and_level() -> (Vec<Vec3>, Vec<Vec3>) {
        let f = 50_000.0;
        let (inc, h) = (65f64.to_radians(), f * 65f64.to_radians().cos());
        let level = (0..4_000)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / 4_000.0;
                [h * a.cos(), h * a.sin(), f * inc.sin()]
            })
            .collect();
        (attitudes(4_000, f), level)
    }

    /// A gradient between the probes: a fixed difference of `g` nT along a direction not the
    /// field's.
    fn shifted(field: &[Vec3], g: f64) -> Vec<Vec3> {
        field
            .iter()
            .map(|b| [b[0] + 0.6 * g, b[1] - 0.48 * g, b[2] + 0.64 * g])
            .collect()
    }

    /// The statistic's margins: probes 1 m apart in a 50 000 nT field with a 50 nT/m gradient
    /// (a survey) and a 5 000 nT/m one (a strong source), and the same probe with x and y swapped
    /// or one axis inverted, over attitudes spread on the sphere and over a level survey
    /// (inclination 65°, headings all round).
    #[test]
    fn aligned_probes_agree_and_a_swapped_or_inverted_axis_does_not() {
        let (sphere, level) = sphere_and_level();
        for (name, field) in [("sphere", &sphere), ("level", &level)] {
            let shifted = |g: f64| shifted(field, g);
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

    /// The turn's margins: a probe corrected with a transposed alignment (mounted 0.5° and
    /// 0.1° from the reference, so turned by twice that) is refused as turned; gradients of
    /// 50 and 5 000 nT/m over 1 m, sensor noise of 1 and 100 nT (a MEMS probe), and a correct
    /// alignment left 10⁻⁵ rad off are not, over attitudes on the sphere and a level survey.
    #[test]
    fn a_turned_probe_is_refused_and_gradients_and_noise_are_not() {
        let (sphere, level) = sphere_and_level();
        // Deterministic noise: a fixed pseudo-random sequence, ±`nt` nT per axis.
        let noisy = |field: &[Vec3], nt: f64| -> Vec<Vec3> {
            let mut state = 0x9e37_79b9_7f4a_7c15_u64;
            let mut next = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            };
            field
                .iter()
                .map(|b| [b[0] + nt * next(), b[1] + nt * next(), b[2] + nt * next()])
                .collect()
        };
        let turn = |field: &[Vec3], angle_rad: f64| -> Vec<Vec3> {
            // About an axis that is not the field's.
            let r = Rotation::from_rotation_vector(&[
                0.6 * angle_rad,
                -0.48 * angle_rad,
                0.64 * angle_rad,
            ]);
            field.iter().map(|b| r.apply(b)).collect()
        };
        for (name, field) in [("sphere", &sphere), ("level", &level)] {
            let shifted = |g: f64| shifted(field, g);
            let cases: [(&str, Vec<Vec3>, bool); 7] = [
                (
                    "transposed, mounted 0.5° apart",
                    turn(field, 1f64.to_radians()),
                    true,
                ),
                (
                    "transposed, mounted 0.1° apart",
                    turn(field, 0.2f64.to_radians()),
                    true,
                ),
                ("aligned, 1e-5 rad left", turn(field, 1e-5), false),
                ("50 nT/m", shifted(50.0), false),
                ("5000 nT/m", shifted(5_000.0), false),
                ("1 nT noise", noisy(field, 1.0), false),
                ("100 nT noise", noisy(field, 100.0), false),
            ];
            for (case, probe, turned) in cases {
                let v = compare(&probe, field, (1, 0));
                println!(
                    "{name}, {case}: across {:.2e}, along {:.2e}, whole {:.2e}",
                    v.median_across, v.median_along, v.median_ratio
                );
                assert_eq!(v.turned(), turned, "{name}, {case}: {v:?}");
                assert_eq!(v.refused(), turned, "{name}, {case}: {v:?}");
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

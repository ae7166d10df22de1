//! The two-axis turntable: which attitudes, how long it dwells, how it moves between them.
//!
//! The outer axis is the lab vertical (azimuth), the inner axis the bar's y axis (tilt), so the
//! bar-to-lab rotation is `R = Rz(azimuth) · Ry(tilt)`. The turntable dwells at each attitude,
//! then moves to the next one in `move_s` with a cosine velocity profile (zero speed at both
//! ends), each axis along the shorter way round.

use fluxcal_model::Mat3;
use fluxcal_model::linalg::mat_mul;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, finite, non_negative, positive};
use crate::rotation::{rot_y, rot_z};

/// One turntable attitude, degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Attitude {
    /// Rotation of the outer stage about the lab vertical (lab z), degrees.
    pub azimuth_deg: f64,
    /// Rotation of the inner stage about the bar's y axis, degrees; 0 is the bar horizontal,
    /// +90 turns the bar's x axis to point down.
    pub tilt_deg: f64,
}

impl Attitude {
    /// The bar-to-lab rotation `R = Rz(azimuth) · Ry(tilt)`: `B_lab = R B_bar`.
    pub fn bar_to_lab(&self) -> Mat3 {
        mat_mul(
            &rot_z(self.azimuth_deg.to_radians()),
            &rot_y(self.tilt_deg.to_radians()),
        )
    }
}

/// The attitudes the turntable visits, in order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum AttitudeSchedule {
    /// Every combination, tilt in the outer loop (the azimuth sweeps at each tilt).
    Grid {
        /// Tilts, degrees.
        tilt_deg: Vec<f64>,
        /// Azimuths, degrees.
        azimuth_deg: Vec<f64>,
    },
    /// `count` attitudes with the tilt stepping evenly through a full turn and the azimuth
    /// advancing by the golden angle (≈137.5°): a well-spread set of any size.
    Spiral {
        /// The number of attitudes.
        count: usize,
    },
    /// An explicit list.
    List(Vec<Attitude>),
}

impl AttitudeSchedule {
    /// The number of attitudes.
    pub fn len(&self) -> usize {
        match self {
            AttitudeSchedule::Grid {
                tilt_deg,
                azimuth_deg,
            } => tilt_deg.len() * azimuth_deg.len(),
            AttitudeSchedule::Spiral { count } => *count,
            AttitudeSchedule::List(list) => list.len(),
        }
    }

    /// Whether there is no attitude.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The attitudes, in the order they are visited.
    pub fn attitudes(&self) -> Vec<Attitude> {
        match self {
            AttitudeSchedule::Grid {
                tilt_deg,
                azimuth_deg,
            } => tilt_deg
                .iter()
                .flat_map(|&tilt_deg| {
                    azimuth_deg.iter().map(move |&azimuth_deg| Attitude {
                        azimuth_deg,
                        tilt_deg,
                    })
                })
                .collect(),
            AttitudeSchedule::Spiral { count } => {
                let golden_deg = 180.0 * (3.0 - 5f64.sqrt());
                (0..*count)
                    .map(|i| Attitude {
                        azimuth_deg: (i as f64 * golden_deg) % 360.0,
                        tilt_deg: -180.0 + 360.0 * (i as f64 + 0.5) / *count as f64,
                    })
                    .collect()
            }
            AttitudeSchedule::List(list) => list.clone(),
        }
    }
}

/// The turntable's program.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurntableConfig {
    /// The attitudes, in order.
    pub attitudes: AttitudeSchedule,
    /// Time spent still at each attitude, s.
    pub dwell_s: f64,
    /// Time taken to move from one attitude to the next, s.
    pub move_s: f64,
}

/// A checked turntable program with its attitudes listed.
#[derive(Clone, Debug)]
pub(crate) struct Schedule {
    pub(crate) attitudes: Vec<Attitude>,
    pub(crate) dwell_s: f64,
    pub(crate) move_s: f64,
}

impl Schedule {
    pub(crate) fn new(config: &TurntableConfig) -> Result<Self> {
        if config.attitudes.is_empty() {
            return Err(SimError::NoAttitudes {
                parameter: "turntable.attitudes".into(),
            });
        }
        let attitudes = config.attitudes.attitudes();
        for (i, a) in attitudes.iter().enumerate() {
            finite(
                &format!("turntable.attitudes[{i}].azimuth_deg"),
                a.azimuth_deg,
            )?;
            finite(&format!("turntable.attitudes[{i}].tilt_deg"), a.tilt_deg)?;
        }
        let dwell_s = positive("turntable.dwell_s", config.dwell_s)?;
        let move_s = non_negative("turntable.move_s", config.move_s)?;
        let schedule = Schedule {
            attitudes,
            dwell_s,
            move_s,
        };
        finite("turntable: the session's duration", schedule.duration_s())?;
        Ok(schedule)
    }

    /// From the start of the first dwell to the end of the last, s.
    pub(crate) fn duration_s(&self) -> f64 {
        let n = self.attitudes.len() as f64;
        n * self.dwell_s + (n - 1.0) * self.move_s
    }

    /// The still window of attitude `i`, s.
    pub(crate) fn dwell_window(&self, i: usize) -> (f64, f64) {
        let start = i as f64 * (self.dwell_s + self.move_s);
        (start, start + self.dwell_s)
    }

    /// Azimuth and tilt at time `t`, degrees; before 0 and after the end the turntable is still.
    pub(crate) fn angles_deg_at(&self, t: f64) -> (f64, f64) {
        let period = self.dwell_s + self.move_s;
        // No underflow: `Schedule::new` refuses an empty attitude list.
        let last = self.attitudes.len() - 1;
        let i = if t <= 0.0 {
            0
        } else {
            ((t / period).floor() as usize).min(last)
        };
        let here = self.attitudes[i];
        let into_move = t - i as f64 * period - self.dwell_s;
        if i == last || into_move <= 0.0 {
            return (here.azimuth_deg, here.tilt_deg);
        }
        let next = self.attitudes[i + 1];
        let progress = (into_move / self.move_s).min(1.0);
        let ease = 0.5 * (1.0 - (std::f64::consts::PI * progress).cos());
        (
            here.azimuth_deg + ease * shorter_way(here.azimuth_deg, next.azimuth_deg),
            here.tilt_deg + ease * shorter_way(here.tilt_deg, next.tilt_deg),
        )
    }

    /// The bar-to-lab rotation at time `t`.
    pub(crate) fn bar_to_lab_at(&self, t: f64) -> Mat3 {
        let (azimuth_deg, tilt_deg) = self.angles_deg_at(t);
        Attitude {
            azimuth_deg,
            tilt_deg,
        }
        .bar_to_lab()
    }
}

/// The signed turn from `from` to `to`, degrees, in (−180, 180].
pub(crate) fn shorter_way(from: f64, to: f64) -> f64 {
    let d = (to - from).rem_euclid(360.0);
    if d > 180.0 { d - 360.0 } else { d }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schedule() -> Schedule {
        Schedule::new(&TurntableConfig {
            attitudes: AttitudeSchedule::List(vec![
                Attitude {
                    azimuth_deg: 350.0,
                    tilt_deg: 0.0,
                },
                Attitude {
                    azimuth_deg: 10.0,
                    tilt_deg: 90.0,
                },
            ]),
            dwell_s: 12.0,
            move_s: 4.0,
        })
        .unwrap()
    }

    #[test]
    fn dwells_and_moves_follow_each_other() {
        let s = schedule();
        assert_eq!(s.duration_s(), 28.0);
        assert_eq!(s.dwell_window(1), (16.0, 28.0));
        assert_eq!(s.angles_deg_at(-1.0), (350.0, 0.0));
        assert_eq!(s.angles_deg_at(11.9), (350.0, 0.0));
        // Half way through the move: half way along the shorter way (350° → 370°).
        let (az, tilt) = s.angles_deg_at(14.0);
        assert!((az - 360.0).abs() < 1e-12 && (tilt - 45.0).abs() < 1e-12);
        assert_eq!(s.angles_deg_at(16.0), (10.0, 90.0));
        assert_eq!(s.angles_deg_at(100.0), (10.0, 90.0));
    }

    #[test]
    fn motion_is_smooth() {
        let s = schedule();
        let dt = 1e-3;
        let mut previous = s.angles_deg_at(12.0).1;
        let mut max_step: f64 = 0.0;
        for k in 1..=4000 {
            let tilt = s.angles_deg_at(12.0 + k as f64 * dt).1;
            max_step = max_step.max((tilt - previous).abs());
            previous = tilt;
        }
        // Peak speed of the cosine profile: π/2 · 90° / 4 s ≈ 35 °/s, i.e. 0.035° per ms.
        assert!(max_step < 0.0354, "{max_step}");
    }

    #[test]
    fn grid_and_spiral_sizes() {
        let grid = AttitudeSchedule::Grid {
            tilt_deg: vec![0.0, 90.0],
            azimuth_deg: vec![0.0; 3],
        };
        assert_eq!(grid.attitudes().len(), 6);
        assert_eq!(grid.attitudes()[3].tilt_deg, 90.0);
        assert_eq!(AttitudeSchedule::Spiral { count: 17 }.attitudes().len(), 17);
        let empty = TurntableConfig {
            attitudes: AttitudeSchedule::Spiral { count: 0 },
            dwell_s: 1.0,
            move_s: 1.0,
        };
        assert!(matches!(
            Schedule::new(&empty),
            Err(SimError::NoAttitudes { .. })
        ));
    }
}

//! Gaussian noise that costs nothing when it is switched off.

use rand::Rng;
use rand_distr::{Distribution, Normal};

/// Zero-mean Gaussian noise of a given standard deviation (nT); `None` when it is zero, so a
/// noise-free run draws no numbers and stays exact.
pub(crate) struct Gaussian(Option<Normal<f64>>);

impl Gaussian {
    /// The caller has checked that `std_dev` is finite and not negative.
    pub(crate) fn new(std_dev: f64) -> Self {
        Gaussian(if std_dev > 0.0 {
            Normal::new(0.0, std_dev).ok()
        } else {
            None
        })
    }

    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        self.0.as_ref().map_or(0.0, |n| n.sample(rng))
    }
}

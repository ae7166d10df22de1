//! fluxcal-solve (work in progress)

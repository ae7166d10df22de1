//! fluxcal-sim (work in progress)

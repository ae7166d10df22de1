//! fluxcal-align (work in progress)

//! fluxcal-calfile (work in progress)

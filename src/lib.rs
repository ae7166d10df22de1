//! fluxcal facade

//! One module per subcommand.

pub mod apply;
pub mod calibrate;
pub mod compare;
pub mod demo;
pub mod fit;
pub mod plan;
pub mod simulate;
pub mod solvers;

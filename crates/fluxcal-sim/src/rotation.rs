//! Rotation matrices (row-major, active: `R v` turns `v`): the model crate's shared ones.

pub(crate) use fluxcal_model::rotation::{axis_angle_to_matrix as axis_angle, rot_y, rot_z};

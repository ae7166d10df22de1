//! Rotation matrices: the model crate's shared implementation (`fluxcal_model::rotation`).

pub use fluxcal_model::rotation::{
    IDENTITY, angle_between, apply, axis_angle_to_matrix, matrix_to_axis_angle,
    orthogonality_error, rotate_in_place, rotate_into, rotation_angle, rotation_from_small_angles,
    rotation_vector,
};

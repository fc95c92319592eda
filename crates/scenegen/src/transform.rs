//! Node transforms for the scene generator: translation, rotation and scale as glTF stores
//! them, plus the rotation that turns a glTF light (which shines down its local -Z) towards a
//! wanted world direction.

use glam::{Mat4, Quat, Vec3};

/// A glTF node transform: `T · R · S`, rotation as a unit quaternion `[x, y, z, w]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Translation T, in the parent's frame (metres).
    pub translation: [f32; 3],
    /// Rotation R, a unit quaternion `[x, y, z, w]`.
    pub rotation: [f32; 4],
    /// Scale S, per axis.
    pub scale: [f32; 3],
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// No translation, no rotation, unit scale.
    pub const IDENTITY: Transform = Transform {
        translation: [0.0; 3],
        rotation: [0.0, 0.0, 0.0, 1.0],
        scale: [1.0; 3],
    };

    /// A pure translation.
    pub fn at(translation: [f32; 3]) -> Self {
        Transform {
            translation,
            ..Self::IDENTITY
        }
    }

    /// This transform with its rotation replaced by `angle` radians about +Y.
    pub fn rotated_y(self, angle: f32) -> Self {
        let (sin, cos) = (0.5 * angle).sin_cos();
        Transform {
            rotation: [0.0, sin, 0.0, cos],
            ..self
        }
    }

    /// This transform with its rotation replaced by `rotation` (`[x, y, z, w]`).
    pub fn with_rotation(self, rotation: [f32; 4]) -> Self {
        Transform { rotation, ..self }
    }

    /// This transform with its scale replaced by `scale`.
    pub fn scaled(self, scale: [f32; 3]) -> Self {
        Transform { scale, ..self }
    }

    /// The 4×4 matrix `T · R · S` (column vectors).
    pub fn matrix(&self) -> Mat4 {
        Mat4::from_scale_rotation_translation(
            Vec3::from(self.scale),
            Quat::from_array(self.rotation),
            Vec3::from(self.translation),
        )
    }
}

/// The rotation `[x, y, z, w]` that maps the local -Z axis onto `direction`.
///
/// Any roll about the direction is as good as another for a light. Directions in the -Z
/// hemisphere get the shortest arc from -Z; the others a half turn about +Y (which takes -Z to
/// +Z) followed by the shortest arc from +Z, so no case comes near the antiparallel
/// singularity. Returns `None` when `direction` is zero or not finite.
pub fn rotation_from_direction(direction: [f32; 3]) -> Option<[f32; 4]> {
    let direction = Vec3::from(direction);
    if !direction.is_finite() {
        return None;
    }
    // Divide by the largest component first, so that tiny or huge vectors normalize.
    let largest = direction.abs().max_element();
    if largest <= 0.0 {
        return None;
    }
    let to = (direction / largest).normalize();
    let rotation = if to.z <= 0.0 {
        shortest_arc(Vec3::NEG_Z, to)
    } else {
        let half_turn_about_y = Quat::from_xyzw(0.0, 1.0, 0.0, 0.0);
        shortest_arc(Vec3::Z, to) * half_turn_about_y
    };
    Some(rotation.normalize().to_array())
}

/// The shortest rotation from unit `from` to unit `to`, for `from · to >= 0` (where it is well
/// conditioned: no snapping of small angles to the identity).
fn shortest_arc(from: Vec3, to: Vec3) -> Quat {
    let axis = from.cross(to);
    Quat::from_xyzw(axis.x, axis.y, axis.z, 1.0 + from.dot(to)).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn maps_neg_z_to(direction: [f32; 3]) {
        let rotation = rotation_from_direction(direction).expect("valid direction");
        let q = Quat::from_array(rotation);
        assert!((q.length() - 1.0).abs() < 1e-5, "not unit: {rotation:?}");
        let got = q * Vec3::NEG_Z;
        let direction = Vec3::from(direction);
        let want = (direction / direction.abs().max_element()).normalize();
        assert!(
            got.distance(want) < 1e-5,
            "direction {direction:?}: -Z maps to {got:?}, want {want:?}"
        );
    }

    #[test]
    fn direction_rotation_covers_the_axes_and_the_singular_cases() {
        for direction in [
            [0.0, -1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, -1.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, -3.0, 0.0],
            [1e-7, 0.0, 1.0],
            [0.0, 1e-4, 1.0],
            [0.0, 1e-4, -1.0],
            [0.25, -0.6, 0.76],
            [-2.0, -4.6, -1.95],
            [1e-20, -1e-20, 0.0],
            [1e20, 3e20, -1e20],
        ] {
            maps_neg_z_to(direction);
        }
    }

    #[test]
    fn straight_down_is_a_quarter_turn_about_x() {
        let rotation = rotation_from_direction([0.0, -1.0, 0.0]).expect("valid");
        let half = std::f32::consts::FRAC_1_SQRT_2;
        let want = [-half, 0.0, 0.0, half];
        for (got, want) in rotation.iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{rotation:?}");
        }
    }

    #[test]
    fn degenerate_directions_have_no_rotation() {
        assert_eq!(rotation_from_direction([0.0, 0.0, 0.0]), None);
        assert_eq!(rotation_from_direction([f32::NAN, 0.0, -1.0]), None);
        assert_eq!(rotation_from_direction([f32::INFINITY, 0.0, 0.0]), None);
    }

    #[test]
    fn rotated_y_turns_plus_z_into_plus_x() {
        let t = Transform::at([1.0, 2.0, 3.0]).rotated_y(std::f32::consts::FRAC_PI_2);
        let p = t.matrix().transform_point3(Vec3::Z);
        assert!(p.distance(Vec3::new(2.0, 2.0, 3.0)) < 1e-6, "{p:?}");
    }
}

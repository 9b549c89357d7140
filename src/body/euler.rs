//! XYZ Euler angles, the order joint limits are written in: glam's
//! `Quat::to_euler(EulerRot::XYZ)` and `Quat::from_euler(EulerRot::XYZ, ..)` to the bit,
//! written out for that one order. glam's conversions pick the axes of any of 24 orders
//! at run time; key postures clamp joints to their limits hundreds of times a block.

use glam::{Quat, Vec3};

/// `q.to_euler(EulerRot::XYZ)` as a vector: the same operations, in the same order.
#[inline]
pub(crate) fn to_xyz(q: Quat) -> Vec3 {
    // `Mat3::from_quat`, the entries the angles read.
    let (x2, y2, z2) = (q.x + q.x, q.y + q.y, q.z + q.z);
    let (xx, xy, xz) = (q.x * x2, q.x * y2, q.x * z2);
    let (yy, yz, zz) = (q.y * y2, q.y * z2, q.z * z2);
    let (wx, wy, wz) = (q.w * x2, q.w * y2, q.w * z2);
    let (c0x, c1x) = (1.0 - (yy + zz), xy - wz);
    let (c1y, c1z) = (1.0 - (xx + zz), yz + wx);
    let (c2x, c2y, c2z) = (xz + wy, yz - wx, 1.0 - (xx + yy));
    let cy = (c0x * c0x + c1x * c1x).sqrt();
    let angles = if cy > 16.0 * f32::EPSILON {
        Vec3::new(c2y.atan2(c2z), (-c2x).atan2(cy), c1x.atan2(c0x))
    } else {
        // Gimbal lock: X from the second column, Z zero.
        Vec3::new((-c1z).atan2(c1y), (-c2x).atan2(cy), 0.0)
    };
    -angles
}

/// `Quat::from_euler(EulerRot::XYZ, e.x, e.y, e.z)`: the same operations, in the same
/// order.
#[inline]
pub(crate) fn from_xyz(e: Vec3) -> Quat {
    let (si, ci) = (e.x * 0.5).sin_cos();
    let (sj, cj) = (-e.y * 0.5).sin_cos();
    let (sh, ch) = (e.z * 0.5).sin_cos();
    let (cc, cs, sc, ss) = (ci * ch, ci * sh, si * ch, si * sh);
    Quat::from_xyzw(
        cj * sc - sj * cs,
        -(cj * ss + sj * cc),
        cj * cs - sj * sc,
        cj * cc + sj * ss,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::EulerRot;

    fn bits(v: [f32; 4]) -> [u32; 4] {
        v.map(f32::to_bits)
    }

    /// Both conversions are glam's to the bit: on random rotations, at and near the
    /// gimbal lock, at ±0 and half turns, and on angles past ±π.
    #[test]
    fn xyz_conversions_are_glams_to_the_bit() {
        let mut next = crate::lanes::signed_noise(0x5eed_e0e1_u32);
        let mut quats: Vec<Quat> = (0..20_000)
            .map(|_| Quat::from_xyzw(next(), next(), next(), next()).normalize())
            .collect();
        let lock = std::f32::consts::FRAC_PI_2;
        for y in [lock, -lock, lock - 1e-4, -lock + 3e-4, 0.0, -0.0] {
            for x in [0.0, -0.0, 0.3, -2.9, std::f32::consts::PI] {
                for z in [0.0, -0.0, 1.1, -0.4] {
                    quats.push(Quat::from_euler(EulerRot::XYZ, x, y, z));
                }
            }
        }
        quats.extend([
            Quat::IDENTITY,
            -Quat::IDENTITY,
            Quat::from_xyzw(1.0, 0.0, 0.0, 0.0),
        ]);
        for q in quats {
            let (x, y, z) = q.to_euler(EulerRot::XYZ);
            let got = to_xyz(q);
            assert_eq!(
                bits([got.x, got.y, got.z, 0.0]),
                bits([x, y, z, 0.0]),
                "{q}"
            );
        }
        for _ in 0..20_000 {
            let e = Vec3::new(next(), next(), next()) * 4.0;
            let want = Quat::from_euler(EulerRot::XYZ, e.x, e.y, e.z);
            assert_eq!(bits(from_xyz(e).to_array()), bits(want.to_array()), "{e}");
        }
        for e in [Vec3::ZERO, -Vec3::ZERO, Vec3::new(-0.0, 0.0, -0.0)] {
            let want = Quat::from_euler(EulerRot::XYZ, e.x, e.y, e.z);
            assert_eq!(bits(from_xyz(e).to_array()), bits(want.to_array()), "{e}");
        }
    }
}

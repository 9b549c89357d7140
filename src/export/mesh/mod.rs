//! The body the glTF export skins: a humanoid of closed, smoothly skinned surfaces
//! (tapered tubes and swept ellipses) fitted to a skeleton's rest positions
//! ([`humanoid`]).
//!
//! Every part is a sweep: rings of an ellipse along a path, closed at both ends by a
//! pole. A vertex is bound to at most four joints with weights that sum to 1, blended
//! where the surface passes a joint ([`Chain`]), so elbows and spines bend instead of
//! breaking. Normals are the area-weighted average of the faces of the vertex's own
//! part. Parts overlap where they meet (an arm's top inside the shoulder) rather than
//! being welded, so each stays closed.

mod humanoid;
mod limbs;
mod trunk;

use glam::{Vec2, Vec3};

pub(crate) use humanoid::humanoid;

use crate::body::JointId;

/// Most joints that move one vertex (glTF's `JOINTS_0`/`WEIGHTS_0`).
pub(crate) const INFLUENCES: usize = 4;
/// Weights below this share are dropped (and the rest renormalised).
const MIN_WEIGHT: f32 = 1e-3;

/// The joints that move a vertex and their weights: heaviest first, summing to 1,
/// unused slots with joint 0 and weight 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Influence {
    pub joints: [u16; INFLUENCES],
    pub weights: [f32; INFLUENCES],
}

impl Influence {
    /// Bound to `joint` alone.
    pub(super) fn rigid(joint: JointId) -> Influence {
        Influence {
            joints: [joint as u16, 0, 0, 0],
            weights: [1.0, 0.0, 0.0, 0.0],
        }
    }

    /// The heaviest [`INFLUENCES`] of `pairs` (a joint may repeat; its weights add),
    /// renormalised. Negative weights count as 0; all-zero input binds to the first joint.
    pub(super) fn blend(pairs: &[(JointId, f32)]) -> Influence {
        let mut merged: Vec<(JointId, f32)> = Vec::with_capacity(pairs.len());
        for &(j, w) in pairs {
            let w = if w.is_finite() { w.max(0.0) } else { 0.0 };
            match merged.iter_mut().find(|(k, _)| *k == j) {
                Some(m) => m.1 += w,
                None => merged.push((j, w)),
            }
        }
        merged.sort_by(|a, b| b.1.total_cmp(&a.1));
        merged.truncate(INFLUENCES);
        let total: f32 = merged.iter().map(|m| m.1).sum();
        if total <= 0.0 {
            return Influence::rigid(pairs.first().map_or(0, |p| p.0));
        }
        merged.retain(|m| m.1 / total >= MIN_WEIGHT);
        let total: f32 = merged.iter().map(|m| m.1).sum();
        let mut out = Influence {
            joints: [0; INFLUENCES],
            weights: [0.0; INFLUENCES],
        };
        for (k, (j, w)) in merged.iter().enumerate() {
            out.joints[k] = *j as u16;
            out.weights[k] = w / total;
        }
        // The rounding left over goes to the heaviest, so the sum is 1 in f32.
        out.weights[0] = 1.0 - out.weights[1..].iter().sum::<f32>();
        out
    }

    /// `(1 − t)·self + t·other`.
    pub(super) fn mix(&self, other: &Influence, t: f32) -> Influence {
        let t = t.clamp(0.0, 1.0);
        let mut pairs = [(0, 0.0); 2 * INFLUENCES];
        for k in 0..INFLUENCES {
            pairs[k] = (self.joints[k] as JointId, self.weights[k] * (1.0 - t));
            pairs[INFLUENCES + k] = (other.joints[k] as JointId, other.weights[k] * t);
        }
        Influence::blend(&pairs)
    }
}

/// Joints along a sweep: each moves the surface from the arc length where its bone
/// begins, blended with its predecessor over `±blend` around that point.
#[derive(Clone, Debug)]
pub(crate) struct Chain {
    links: Vec<Link>,
}

#[derive(Clone, Copy, Debug)]
struct Link {
    joint: JointId,
    start: f32,
    blend: f32,
}

impl Chain {
    /// A chain whose first joint moves everything before the next link.
    pub(super) fn new(first: JointId) -> Chain {
        Chain {
            links: vec![Link {
                joint: first,
                start: f32::NEG_INFINITY,
                blend: 1.0,
            }],
        }
    }

    /// `joint` moves the surface from arc length `start` on (blended over `±blend`).
    pub(super) fn then(mut self, joint: JointId, start: f32, blend: f32) -> Chain {
        self.links.push(Link {
            joint,
            start,
            blend: blend.max(1e-4),
        });
        self
    }

    /// The joints at arc length `arc`: a partition of unity, each link's share the
    /// difference of two smoothsteps (its start and the next link's).
    pub(super) fn at(&self, arc: f32) -> Influence {
        let ramp = |l: &Link| smoothstep((arc - l.start) / l.blend);
        let mut pairs = [(0, 0.0); 16];
        let mut n = 0;
        for (k, l) in self.links.iter().enumerate() {
            let from = if k == 0 { 1.0 } else { ramp(l) };
            let to = self.links.get(k + 1).map_or(0.0, ramp);
            let w = from - to;
            if w > 0.0 {
                if n == pairs.len() {
                    // Only the heaviest four survive anyway; keep the 16 nearest.
                    break;
                }
                pairs[n] = (l.joint, w);
                n += 1;
            }
        }
        Influence::blend(&pairs[..n])
    }
}

/// 0 below −1, 1 above 1, the cubic smoothstep between.
fn smoothstep(x: f32) -> f32 {
    let t = ((x + 1.0) * 0.5).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// What a surface is made of: one glTF material (and primitive) each.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Material {
    Skin,
    Hair,
    Eyes,
    Shirt,
    Trousers,
    Shoes,
}

impl Material {
    pub(super) fn name(self) -> &'static str {
        match self {
            Material::Skin => "skin",
            Material::Hair => "hair",
            Material::Eyes => "eyes",
            Material::Shirt => "shirt",
            Material::Trousers => "trousers",
            Material::Shoes => "shoes",
        }
    }

    /// Base colour, linear RGBA.
    pub(super) fn colour(self) -> [f32; 4] {
        match self {
            Material::Skin => [0.72, 0.52, 0.38, 1.0],
            Material::Hair => [0.06, 0.035, 0.02, 1.0],
            Material::Eyes => [0.015, 0.015, 0.02, 1.0],
            Material::Shirt => [0.12, 0.24, 0.42, 1.0],
            Material::Trousers => [0.05, 0.05, 0.065, 1.0],
            Material::Shoes => [0.03, 0.02, 0.015, 1.0],
        }
    }

    /// How rough the surface looks (glTF metallic-roughness).
    pub(super) fn roughness(self) -> f32 {
        match self {
            Material::Eyes => 0.2,
            Material::Shoes => 0.45,
            _ => 0.8,
        }
    }
}

/// One ring of a sweep: an ellipse around `centre` with half-axes `radii.x` along `u`
/// and `radii.y` along `v`, where `u × v` is the direction of the sweep; `arc` is where
/// it lies along the sweep (what binds it to joints). Zero radii make a pole.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ring {
    pub centre: Vec3,
    pub u: Vec3,
    pub v: Vec3,
    pub radii: Vec2,
    pub arc: f32,
}

impl Ring {
    /// The ring at `centre` facing `along`, its `u` axis `across` made orthogonal to it
    /// (any orthogonal axis when `across` is parallel).
    pub(super) fn new(centre: Vec3, along: Vec3, across: Vec3, radii: Vec2, arc: f32) -> Ring {
        let t = along.normalize_or(Vec3::Y);
        let u = (across - t * across.dot(t))
            .try_normalize()
            .unwrap_or_else(|| t.any_orthonormal_vector());
        Ring {
            centre,
            u,
            v: t.cross(u),
            radii,
            arc,
        }
    }

    /// The sweep's direction here.
    pub(super) fn along(&self) -> Vec3 {
        self.u.cross(self.v)
    }

    /// This ring moved by `ds` along the sweep with its radii scaled by `scale`.
    pub(super) fn shifted(&self, ds: f32, scale: f32) -> Ring {
        Ring {
            centre: self.centre + self.along() * ds,
            radii: self.radii * scale,
            arc: self.arc + ds,
            ..*self
        }
    }

    /// The point at angle `phi` (from `u` toward `v`).
    pub(super) fn point(&self, phi: f32) -> Vec3 {
        let (s, c) = phi.sin_cos();
        self.centre + self.u * (self.radii.x * c) + self.v * (self.radii.y * s)
    }
}

/// How a sweep ends: rounded over `length` (a half ellipsoid), flat (a cuff, a hem), or
/// a pole `length` beyond the last ring (the rings already close the shape).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Cap {
    Round(f32),
    Flat,
    Pole(f32),
}

impl Cap {
    /// Rings after `end` (outward along `dir`, ±1 along the sweep), the pole last.
    fn rings(self, end: &Ring, dir: f32) -> Vec<Ring> {
        match self {
            Cap::Round(length) => {
                let mut out: Vec<Ring> = [0.4f32, 0.7, 0.88, 0.97]
                    .iter()
                    .map(|&x| end.shifted(dir * x * length, (1.0 - x * x).sqrt()))
                    .collect();
                out.push(end.shifted(dir * length, 0.0));
                out
            }
            Cap::Pole(length) => vec![end.shifted(dir * length, 0.0)],
            Cap::Flat => {
                // A thin bevel keeps the rim's normals from averaging the side and the face.
                let bevel = 0.04 * end.radii.min_element();
                vec![
                    end.shifted(dir * bevel, 0.9),
                    end.shifted(dir * bevel * 1.3, 0.0),
                ]
            }
        }
    }
}

/// The triangles of one material, in bind pose.
#[derive(Clone, Debug)]
pub(crate) struct Surface {
    pub material: Material,
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub influences: Vec<Influence>,
    /// Counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// The whole body: a surface per material that has any triangles.
#[derive(Clone, Debug, Default)]
pub(crate) struct BodyMesh {
    pub surfaces: Vec<Surface>,
}

impl BodyMesh {
    fn surface(&mut self, material: Material) -> &mut Surface {
        let k = match self.surfaces.iter().position(|s| s.material == material) {
            Some(k) => k,
            None => {
                self.surfaces.push(Surface {
                    material,
                    positions: Vec::new(),
                    normals: Vec::new(),
                    influences: Vec::new(),
                    triangles: Vec::new(),
                });
                self.surfaces.len() - 1
            }
        };
        &mut self.surfaces[k]
    }

    /// Adds the closed sweep through `rings` (`around` vertices each), capped by
    /// `caps` at its first and last ring; `bind` gives each vertex's joints from its
    /// ring and rest position.
    pub(super) fn sweep(
        &mut self,
        material: Material,
        rings: &[Ring],
        caps: [Cap; 2],
        around: usize,
        bind: impl Fn(&Ring, Vec3) -> Influence,
    ) {
        let (Some(first), Some(last)) = (rings.first(), rings.last()) else {
            return;
        };
        let mut all: Vec<Ring> = caps[0].rings(first, -1.0);
        all.reverse();
        all.extend_from_slice(rings);
        all.extend(caps[1].rings(last, 1.0));

        let s = self.surface(material);
        let base = s.positions.len() as u32;
        let n = around as u32;
        let rings = all.len() as u32;
        let start = s.triangles.len();
        // Vertex `k` of ring `i` (1 ≤ i < rings − 1); the poles are the first and last.
        let at = |i: u32, k: u32| base + 1 + (i - 1) * n + k % n;
        let pole_end = base + 1 + (rings - 2) * n;
        for (i, ring) in all.iter().enumerate() {
            let count = if i == 0 || i + 1 == all.len() {
                1
            } else {
                around
            };
            for k in 0..count {
                let p = ring.point(std::f32::consts::TAU * k as f32 / around as f32);
                s.positions.push(p);
                s.influences.push(bind(ring, p));
            }
        }
        for k in 0..n {
            s.triangles.push([base, at(1, k + 1), at(1, k)]);
            for i in 1..rings - 2 {
                s.triangles.push([at(i, k), at(i, k + 1), at(i + 1, k)]);
                s.triangles
                    .push([at(i, k + 1), at(i + 1, k + 1), at(i + 1, k)]);
            }
            s.triangles
                .push([at(rings - 2, k), at(rings - 2, k + 1), pole_end]);
        }
        let normals = smooth_normals(&s.positions, &s.triangles[start..], base as usize);
        s.normals.extend(normals);
    }
}

/// Area-weighted vertex normals of the triangles `tris`, for the vertices from `base` on.
fn smooth_normals(positions: &[Vec3], tris: &[[u32; 3]], base: usize) -> Vec<Vec3> {
    let mut sum = vec![Vec3::ZERO; positions.len() - base];
    for t in tris {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = (b - a).cross(c - a);
        for i in t {
            sum[*i as usize - base] += n;
        }
    }
    sum.into_iter()
        .map(|n| n.try_normalize().unwrap_or(Vec3::Y))
        .collect()
}

/// Values keyed by arc length, interpolated by a cubic through the keys (Catmull-Rom
/// tangents) and held beyond the ends. Keys must ascend; one not after the one before is
/// dropped.
#[derive(Clone, Debug)]
pub(crate) struct Profile {
    keys: Vec<(f32, Vec3)>,
}

impl Profile {
    pub(super) fn new(keys: impl IntoIterator<Item = (f32, Vec3)>) -> Profile {
        let mut out: Vec<(f32, Vec3)> = Vec::new();
        for (x, v) in keys {
            if out.last().is_none_or(|l| x > l.0) {
                out.push((x, v));
            }
        }
        assert!(!out.is_empty(), "a profile has keys");
        Profile { keys: out }
    }

    /// The first and last key.
    pub(super) fn span(&self) -> (f32, f32) {
        (self.keys[0].0, self.keys[self.keys.len() - 1].0)
    }

    /// The value at `x`.
    pub(super) fn at(&self, x: f32) -> Vec3 {
        let k = &self.keys;
        let n = k.len();
        if n == 1 || x <= k[0].0 || x.is_nan() {
            return k[0].1;
        }
        if x >= k[n - 1].0 {
            return k[n - 1].1;
        }
        let i = k.partition_point(|key| key.0 <= x) - 1;
        let slope = |j: usize| {
            let (a, b) = (j.saturating_sub(1), (j + 1).min(n - 1));
            (k[b].1 - k[a].1) / (k[b].0 - k[a].0)
        };
        let (x0, x1) = (k[i].0, k[i + 1].0);
        let h = x1 - x0;
        let t = (x - x0) / h;
        let (t2, t3) = (t * t, t * t * t);
        k[i].1 * (2.0 * t3 - 3.0 * t2 + 1.0)
            + slope(i) * (h * (t3 - 2.0 * t2 + t))
            + k[i + 1].1 * (3.0 * t2 - 2.0 * t3)
            + slope(i + 1) * (h * (t3 - t2))
    }
}

/// Rings along the polyline `path` (rest positions), at most `step` apart and at every
/// point of it, with radii `radius(arc)`; `across` gives each ring's `u` axis. Arc
/// lengths start at 0 on `path[0]`.
pub(crate) fn tube(
    path: &[Vec3],
    step: f32,
    across: Vec3,
    radius: impl Fn(f32) -> Vec2,
) -> Vec<Ring> {
    let mut rings = Vec::new();
    let mut arc = 0.0;
    for (i, seg) in path.windows(2).enumerate() {
        let d = seg[1] - seg[0];
        let length = d.length();
        let dir = d.normalize_or(Vec3::NEG_Y);
        let n = (length / step).ceil().max(1.0) as usize;
        for k in 0..n {
            let f = k as f32 / n as f32;
            // At a corner of the path the ring faces the mean of both segments.
            let along = if k == 0 && i > 0 {
                (path[i] - path[i - 1]).normalize_or(dir) + dir
            } else {
                dir
            };
            let a = arc + f * length;
            rings.push(Ring::new(seg[0] + d * f, along, across, radius(a), a));
        }
        arc += length;
        if i + 2 == path.len() {
            rings.push(Ring::new(seg[1], dir, across, radius(arc), arc));
        }
    }
    rings
}

#[cfg(test)]
mod tests;

//! glTF 2.0 binary (`.glb`) writer: one node per joint, a skin over the humanoid body
//! we generate (`export/mesh`), and one animation (rotation of every joint, translation
//! of the root).
//!
//! The body is one primitive per material (skin, hair, eyes, shirt, trousers, shoes),
//! every vertex bound to up to four joints, so any viewer (three.js, Blender, the Khronos
//! sample viewer) shows a moving person without our skeleton conventions. Rest
//! rotations are identity, so a joint's inverse bind matrix is the translation by minus
//! its rest world position. Samplers are LINEAR (slerp for
//! rotations) at the recording's frame times. The file passes the Khronos validator
//! with no errors and no warnings (`tests/gltf_validator.rs`).

use std::io::{self, Write};

use glam::Mat4;
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use json::{accessor, animation, buffer, scene, Index};
use serde_json::Value;

use super::mesh::{self, BodyMesh, Surface};
use crate::body::Skeleton;
use crate::engine::Recording;

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// Writes `rec` on `skel` as a `.glb` file.
pub fn write(out: &mut impl Write, skel: &Skeleton, rec: &Recording) -> io::Result<()> {
    let (root, bin) = document(skel, rec);
    let json = json::serialize::to_vec(&root).map_err(io::Error::other)?;
    write_glb(out, &json, &bin)
}

/// The glTF document and its binary buffer.
fn document(skel: &Skeleton, rec: &Recording) -> (json::Root, Vec<u8>) {
    let mut b = Builder::default();
    let rest = skel.rest_positions();

    // Joint nodes, in skeleton order so that node i is joint i.
    let mut children = vec![Vec::new(); skel.len()];
    for j in 1..skel.len() {
        children[skel.parents()[j] as usize].push(Index::new(j as u32));
    }
    for (j, kids) in children.into_iter().enumerate() {
        b.root.push(scene::Node {
            name: Some(skel.names()[j].clone()),
            translation: Some(skel.offsets()[j].to_array()),
            children: (!kids.is_empty()).then_some(kids),
            ..Default::default()
        });
    }

    let ibm: Vec<[f32; 16]> = rest
        .iter()
        .map(|p| Mat4::from_translation(-*p).to_cols_array())
        .collect();
    let ibm = b.accessor(&ibm, accessor::Type::Mat4, None, false);
    let joints = (0..skel.len() as u32).map(Index::new).collect();
    let skin = b.root.push(json::Skin {
        name: Some(skel.name().to_owned()),
        inverse_bind_matrices: Some(ibm),
        joints,
        skeleton: Some(Index::new(0)),
        extensions: None,
        extras: Default::default(),
    });

    let mesh = b.mesh(&mesh::humanoid(skel));
    let mesh_node = b.root.push(scene::Node {
        name: Some("body".into()),
        mesh: Some(mesh),
        skin: Some(skin),
        ..Default::default()
    });
    let scene = b.root.push(json::Scene {
        name: Some(skel.name().to_owned()),
        nodes: vec![Index::new(0), mesh_node],
        extensions: None,
        extras: Default::default(),
    });
    b.root.scene = Some(scene);
    b.animation(skel, rec);

    b.root.asset = json::Asset {
        generator: Some(concat!("gestus ", env!("CARGO_PKG_VERSION")).into()),
        ..Default::default()
    };
    let length = b.bin.len();
    b.root.push(json::Buffer {
        byte_length: USize64(length as u64),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    (b.root, b.bin)
}

/// The document under construction and its one binary buffer.
#[derive(Default)]
struct Builder {
    root: json::Root,
    bin: Vec<u8>,
}

impl Builder {
    /// Appends `bytes` to the buffer (4-byte aligned) as one view.
    fn view(&mut self, bytes: &[u8], target: Option<buffer::Target>) -> Index<buffer::View> {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.root.push(buffer::View {
            buffer: Index::new(0),
            byte_length: USize64(bytes.len() as u64),
            byte_offset: Some(USize64(offset as u64)),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        })
    }

    /// An f32 accessor over `data` (`N` floats per element), with min/max when `bounds`.
    fn accessor<const N: usize>(
        &mut self,
        data: &[[f32; N]],
        ty: accessor::Type,
        target: Option<buffer::Target>,
        bounds: bool,
    ) -> Index<accessor::Accessor> {
        let view = self.view(bytemuck::cast_slice(data.as_flattened()), target);
        let (min, max) = if bounds {
            let mut lo = [f32::INFINITY; N];
            let mut hi = [f32::NEG_INFINITY; N];
            for e in data {
                for k in 0..N {
                    lo[k] = lo[k].min(e[k]);
                    hi[k] = hi[k].max(e[k]);
                }
            }
            (
                Some(Value::from(lo.to_vec())),
                Some(Value::from(hi.to_vec())),
            )
        } else {
            (None, None)
        };
        self.root.push(accessor::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64(data.len() as u64),
            component_type: Valid(accessor::GenericComponentType(accessor::ComponentType::F32)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(ty),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// A u16 accessor (joint ids).
    fn accessor_u16<const N: usize>(
        &mut self,
        data: &[[u16; N]],
        ty: accessor::Type,
        target: buffer::Target,
    ) -> Index<accessor::Accessor> {
        let view = self.view(bytemuck::cast_slice(data.as_flattened()), Some(target));
        self.root.push(accessor::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64(data.len() as u64),
            component_type: Valid(accessor::GenericComponentType(accessor::ComponentType::U16)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(ty),
            min: None,
            max: None,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// A u32 accessor of triangle indices.
    fn indices(&mut self, triangles: &[[u32; 3]]) -> Index<accessor::Accessor> {
        let target = Some(buffer::Target::ElementArrayBuffer);
        let view = self.view(bytemuck::cast_slice(triangles.as_flattened()), target);
        self.root.push(accessor::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64(3 * triangles.len() as u64),
            component_type: Valid(accessor::GenericComponentType(accessor::ComponentType::U32)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(accessor::Type::Scalar),
            min: None,
            max: None,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// The body mesh: one primitive per surface, each with its material.
    fn mesh(&mut self, body: &BodyMesh) -> Index<json::Mesh> {
        let primitives = body.surfaces.iter().map(|s| self.primitive(s)).collect();
        self.root.push(json::Mesh {
            name: Some("body".into()),
            primitives,
            weights: None,
            extensions: None,
            extras: Default::default(),
        })
    }

    fn primitive(&mut self, surface: &Surface) -> json::mesh::Primitive {
        use accessor::Type::{Vec3, Vec4};
        let vertices = Some(buffer::Target::ArrayBuffer);
        let positions: Vec<[f32; 3]> = surface.positions.iter().map(|p| p.to_array()).collect();
        let normals: Vec<[f32; 3]> = surface.normals.iter().map(|n| n.to_array()).collect();
        let joints: Vec<[u16; 4]> = surface.influences.iter().map(|i| i.joints).collect();
        let weights: Vec<[f32; 4]> = surface.influences.iter().map(|i| i.weights).collect();
        let positions = self.accessor(&positions, Vec3, vertices, true);
        let normals = self.accessor(&normals, Vec3, vertices, false);
        let joints = self.accessor_u16(&joints, Vec4, buffer::Target::ArrayBuffer);
        let weights = self.accessor(&weights, Vec4, vertices, false);
        let indices = self.indices(&surface.triangles);
        let m = surface.material;
        let material = self.root.push(json::Material {
            name: Some(m.name().into()),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor(m.colour()),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(m.roughness()),
                ..Default::default()
            },
            ..Default::default()
        });
        let attributes = [
            (json::mesh::Semantic::Positions, positions),
            (json::mesh::Semantic::Normals, normals),
            (json::mesh::Semantic::Joints(0), joints),
            (json::mesh::Semantic::Weights(0), weights),
        ]
        .into_iter()
        .map(|(s, a)| (Valid(s), a))
        .collect();
        json::mesh::Primitive {
            attributes,
            indices: Some(indices),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
            extensions: None,
            extras: Default::default(),
        }
    }

    /// One animation: per joint a rotation sampler, plus the root's translation.
    fn animation(&mut self, skel: &Skeleton, rec: &Recording) {
        let frames = rec.frames();
        let times: Vec<[f32; 1]> = (0..frames).map(|f| [rec.time(f)]).collect();
        let input = self.accessor(&times, accessor::Type::Scalar, None, true);
        let mut samplers = Vec::with_capacity(skel.len() + 1);
        let mut channels = Vec::with_capacity(skel.len() + 1);
        let mut channel = |node: u32, path, output| {
            let sampler = Index::push(
                &mut samplers,
                animation::Sampler {
                    input,
                    interpolation: Valid(animation::Interpolation::Linear),
                    output,
                    extensions: None,
                    extras: Default::default(),
                },
            );
            channels.push(animation::Channel {
                sampler,
                target: animation::Target {
                    node: Index::new(node),
                    path: Valid(path),
                    extensions: None,
                    extras: Default::default(),
                },
                extensions: None,
                extras: Default::default(),
            });
        };
        let root: Vec<[f32; 3]> = (0..frames).map(|f| rec.world_at(f)[0].to_array()).collect();
        let output = self.accessor(&root, accessor::Type::Vec3, None, false);
        channel(0, animation::Property::Translation, output);
        for j in 0..skel.len() {
            let rot: Vec<[f32; 4]> = (0..frames)
                .map(|f| rec.local_at(f)[j].normalize().to_array())
                .collect();
            let output = self.accessor(&rot, accessor::Type::Vec4, None, false);
            channel(j as u32, animation::Property::Rotation, output);
        }
        self.root.push(json::Animation {
            name: Some("gestus".into()),
            channels,
            samplers,
            extensions: None,
            extras: Default::default(),
        });
    }
}

/// The GLB container: a 12-byte header, the JSON chunk padded with spaces, the binary
/// chunk padded with zeros (both to 4 bytes).
fn write_glb(out: &mut impl Write, json: &[u8], bin: &[u8]) -> io::Result<()> {
    let pad = |n: usize| (4 - n % 4) % 4;
    let json_len = json.len() + pad(json.len());
    let bin_len = bin.len() + pad(bin.len());
    let total = 12 + 8 + json_len + 8 + bin_len;
    let total = u32::try_from(total).map_err(|_| io::Error::other("glb over 4 GiB"))?;
    out.write_all(GLB_MAGIC)?;
    out.write_all(&2u32.to_le_bytes())?;
    out.write_all(&total.to_le_bytes())?;
    out.write_all(&(json_len as u32).to_le_bytes())?;
    out.write_all(&CHUNK_JSON.to_le_bytes())?;
    out.write_all(json)?;
    out.write_all(&b"   "[..pad(json.len())])?;
    out.write_all(&(bin_len as u32).to_le_bytes())?;
    out.write_all(&CHUNK_BIN.to_le_bytes())?;
    out.write_all(bin)?;
    out.write_all(&[0u8; 3][..pad(bin.len())])
}

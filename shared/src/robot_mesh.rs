//! The robot's visual meshes on the wire (`GET /api/v1/robots/{name}/meshes`,
//! docs/robots.md "Meshes"): one triangle list per (link, colour), vertices in the link's
//! frame, metres. Little-endian binary, written by the server once at startup, decoded by the
//! viewer once per robot:
//!
//! ```text
//! "VGRM" · u32 version (1) · u32 part count
//! per part: u32 link (0 = the fixed base, i = moving link i, as `SessionState.links[i − 1]`)
//!           · f32×4 linear RGBA · u32 vertex count V · u32 triangle count T
//!           · V × f32×3 positions · T × u32×3 vertex indices
//! ```

/// The format's magic bytes.
pub const MAGIC: &[u8; 4] = b"VGRM";
/// The format's version.
pub const VERSION: u32 = 1;

/// One triangle list of one link in one colour.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshPart {
    /// 0 = the fixed base, i = moving link i.
    pub link: u32,
    /// Linear RGBA in [0, 1].
    pub rgba: [f32; 4],
    /// Vertex positions in the link's frame, m.
    pub positions: Vec<[f32; 3]>,
    /// Triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// Every visual mesh of a robot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RobotMeshes {
    pub parts: Vec<MeshPart>,
}

/// Why a byte string is not a mesh set.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub enum MeshFormatError {
    #[error("not a vguide mesh set (magic bytes)")]
    Magic,
    #[error("mesh format version {got}, this build reads {VERSION}")]
    Version { got: u32 },
    #[error("truncated at byte {at}")]
    Truncated { at: usize },
    #[error("part {part}: triangle index {index} ≥ vertex count {vertices}")]
    Index {
        part: usize,
        index: u32,
        vertices: u32,
    },
}

impl RobotMeshes {
    /// Triangles over all parts.
    pub fn triangle_count(&self) -> usize {
        self.parts.iter().map(|p| p.triangles.len()).sum()
    }

    /// The binary form (see the module doc).
    pub fn encode(&self) -> Vec<u8> {
        let size: usize = 12
            + self
                .parts
                .iter()
                .map(|p| 28 + 12 * p.positions.len() + 12 * p.triangles.len())
                .sum::<usize>();
        let mut out = Vec::with_capacity(size);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(self.parts.len() as u32).to_le_bytes());
        for p in &self.parts {
            out.extend_from_slice(&p.link.to_le_bytes());
            for c in p.rgba {
                out.extend_from_slice(&c.to_le_bytes());
            }
            out.extend_from_slice(&(p.positions.len() as u32).to_le_bytes());
            out.extend_from_slice(&(p.triangles.len() as u32).to_le_bytes());
            for v in p.positions.iter().flatten() {
                out.extend_from_slice(&v.to_le_bytes());
            }
            for i in p.triangles.iter().flatten() {
                out.extend_from_slice(&i.to_le_bytes());
            }
        }
        out
    }

    /// Reads the binary form, checking every index.
    pub fn decode(bytes: &[u8]) -> Result<Self, MeshFormatError> {
        let mut r = Reader { bytes, at: 0 };
        if r.take(4)? != MAGIC {
            return Err(MeshFormatError::Magic);
        }
        let version = r.u32()?;
        if version != VERSION {
            return Err(MeshFormatError::Version { got: version });
        }
        let n = r.u32()? as usize;
        let mut parts = Vec::with_capacity(n.min(4096));
        for part in 0..n {
            let link = r.u32()?;
            let rgba = [r.f32()?, r.f32()?, r.f32()?, r.f32()?];
            let vertices = r.u32()?;
            let tris = r.u32()? as usize;
            // Bounds first: a corrupt count must not allocate gigabytes.
            r.need(12 * vertices as usize + 12 * tris)?;
            let positions = (0..vertices)
                .map(|_| Ok([r.f32()?, r.f32()?, r.f32()?]))
                .collect::<Result<Vec<_>, MeshFormatError>>()?;
            let mut triangles = Vec::with_capacity(tris);
            for _ in 0..tris {
                let t = [r.u32()?, r.u32()?, r.u32()?];
                if let Some(&index) = t.iter().find(|&&i| i >= vertices) {
                    return Err(MeshFormatError::Index {
                        part,
                        index,
                        vertices,
                    });
                }
                triangles.push(t);
            }
            parts.push(MeshPart {
                link,
                rgba,
                positions,
                triangles,
            });
        }
        Ok(Self { parts })
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn need(&self, n: usize) -> Result<(), MeshFormatError> {
        if self.bytes.len().saturating_sub(self.at) < n {
            return Err(MeshFormatError::Truncated {
                at: self.bytes.len(),
            });
        }
        Ok(())
    }
    fn take(&mut self, n: usize) -> Result<&[u8], MeshFormatError> {
        self.need(n)?;
        let s = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, MeshFormatError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn f32(&mut self) -> Result<f32, MeshFormatError> {
        Ok(f32::from_bits(self.u32()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> RobotMeshes {
        RobotMeshes {
            parts: vec![
                MeshPart {
                    link: 3,
                    rgba: [0.1, 0.2, 0.3, 1.0],
                    positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]],
                    triangles: vec![[0, 1, 2]],
                },
                MeshPart::default(),
            ],
        }
    }

    #[test]
    fn a_mesh_set_round_trips() {
        let m = sample();
        let bytes = m.encode();
        assert_eq!(RobotMeshes::decode(&bytes).unwrap(), m);
        assert_eq!(m.triangle_count(), 1);
    }

    #[test]
    fn corrupt_input_is_an_error_not_a_panic() {
        let bytes = sample().encode();
        for cut in 0..bytes.len() {
            assert!(RobotMeshes::decode(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert_eq!(RobotMeshes::decode(&bad), Err(MeshFormatError::Magic));
        // An index past the vertices.
        let mut bad = bytes.clone();
        let tri = 12 + 28 + 36;
        bad[tri..tri + 4].copy_from_slice(&7u32.to_le_bytes());
        assert!(matches!(
            RobotMeshes::decode(&bad),
            Err(MeshFormatError::Index { index: 7, .. })
        ));
        // A huge vertex count does not allocate.
        let mut bad = bytes;
        bad[12 + 20..12 + 24].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(RobotMeshes::decode(&bad).is_err());
    }
}

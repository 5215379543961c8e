//! Mesh objects of the 3-D world (docs/world.md "Mesh objects"): where a `mesh_uri` points,
//! reading the mesh there (STL, binary or ASCII, through `stl_io`; Wavefront OBJ through `tobj`),
//! and a cache of the meshes one simulator has read.
//!
//! A `mesh_uri` is resolved against a folder: the recording's (for re-probing), or the world
//! document's (for a world's own meshes). Its forms:
//! - a relative path: against that folder (lexically: `..` climbs the path as written);
//! - an absolute path, or a `file://` URI;
//! - `package://PKG/REST`: `PREFIX/share/PKG/REST` for each prefix of `AMENT_PREFIX_PATH`, then
//!   `DIR/PKG/REST` for each directory of `ROS_PACKAGE_PATH` (ROS 2's and ROS 1's conventions);
//!
//! and any other scheme is refused. A mesh file is at most [`MAX_MESH_BYTES`] and
//! [`MAX_MESH_TRIANGLES`] triangles, its units metres before the object's scale.

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};
use std::sync::{Arc, Mutex};

use grasp::math::{Point, Real};

/// The largest mesh file read (bytes).
pub const MAX_MESH_BYTES: u64 = 64 << 20;

/// The most triangles a mesh may have.
pub const MAX_MESH_TRIANGLES: usize = 1 << 20;

/// A mesh as read: vertices in the mesh file's frame and units, and triangles indexing them.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshData {
    /// The vertices.
    pub vertices: Vec<Point>,
    /// The triangles.
    pub triangles: Vec<[u32; 3]>,
}

/// `path` with `.` and `..` resolved as written (a `..` at the root stays at the root).
fn lexical(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for part in path.components() {
        match part {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push(part);
                }
            }
            other => out.push(other),
        }
    }
    out
}

/// `path` as an absolute path (against the working directory when relative), lexically.
pub fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).map_or_else(|_| lexical(path), |p| lexical(&p))
}

/// The file `uri` names, resolved against `folder` when relative (see the module docs), or why
/// it names none.
pub fn resolve(uri: &str, folder: Option<&Path>) -> Result<PathBuf, String> {
    if uri.is_empty() {
        return Err("the mesh_uri is empty".to_owned());
    }
    if let Some(rest) = uri.strip_prefix("package://") {
        let (package, rest) = rest
            .split_once('/')
            .ok_or_else(|| format!("{uri:?} names no file inside its package"))?;
        let mut candidates = Vec::new();
        for (var, under_share) in [("AMENT_PREFIX_PATH", true), ("ROS_PACKAGE_PATH", false)] {
            for dir in std::env::var_os(var)
                .map(|v| std::env::split_paths(&v).collect::<Vec<_>>())
                .unwrap_or_default()
            {
                let base = if under_share { dir.join("share") } else { dir };
                candidates.push(base.join(package).join(rest));
            }
        }
        return candidates
            .into_iter()
            .find(|p| p.is_file())
            .map(|p| lexical(&p))
            .ok_or_else(|| {
                format!(
                    "package {package:?} of {uri:?} is in no directory of AMENT_PREFIX_PATH or \
                     ROS_PACKAGE_PATH"
                )
            });
    }
    let path = match uri.strip_prefix("file://") {
        Some(path) => PathBuf::from(path),
        None if uri.contains("://") => {
            return Err(format!(
                "{uri:?}: only paths, file:// and package:// URIs are read"
            ));
        }
        None => PathBuf::from(uri),
    };
    if path.is_absolute() {
        return Ok(lexical(&path));
    }
    match folder {
        Some(folder) => Ok(lexical(&folder.join(path))),
        None => Err(format!(
            "{uri:?} is relative, and there is no recording folder to resolve it against"
        )),
    }
}

/// `target` relative to the folder `from` (both absolute), for a `mesh_uri` that moves with
/// the recording; `target` itself when they share no root.
pub fn relative_to(target: &Path, from: &Path) -> PathBuf {
    let (target, from) = (lexical(target), lexical(from));
    let t: Vec<Component> = target.components().collect();
    let f: Vec<Component> = from.components().collect();
    let common = t.iter().zip(&f).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return target;
    }
    let mut out = PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for part in &t[common..] {
        out.push(part);
    }
    out
}

/// Reads the mesh file at `path` by its extension (`.stl`, `.obj`, any case), or says why not.
pub fn read(path: &Path) -> Result<MeshData, String> {
    let bytes =
        schemas::input::read_file_capped(path, MAX_MESH_BYTES).map_err(|e| e.to_string())?;
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or_default();
    parse(&bytes, extension)
}

/// The mesh in `bytes`, a file of `extension` (`stl` or `obj`, any case), or why it is none.
pub fn parse(bytes: &[u8], extension: &str) -> Result<MeshData, String> {
    let mesh = match extension.to_ascii_lowercase().as_str() {
        "stl" => read_stl(bytes)?,
        "obj" => read_obj(bytes)?,
        other => {
            return Err(format!(
                "a mesh must be .stl or .obj, not {:?}",
                if other.is_empty() {
                    "no extension"
                } else {
                    other
                }
            ));
        }
    };
    if mesh.triangles.is_empty() {
        return Err("the mesh has no triangle".to_owned());
    }
    if mesh.triangles.len() > MAX_MESH_TRIANGLES {
        return Err(format!(
            "the mesh has {} triangles (at most {MAX_MESH_TRIANGLES} are read)",
            mesh.triangles.len()
        ));
    }
    if !mesh
        .vertices
        .iter()
        .all(|v| v.iter().all(|c| c.is_finite()))
    {
        return Err("the mesh has a vertex that is not finite".to_owned());
    }
    Ok(mesh)
}

fn index(i: usize) -> Result<u32, String> {
    u32::try_from(i).map_err(|_| format!("vertex index {i} is out of range"))
}

fn read_stl(bytes: &[u8]) -> Result<MeshData, String> {
    // A binary STL's count is checked against its length before stl_io reads it: stl_io reads
    // what is there, but a count that lies is a damaged file, not a shorter mesh.
    let ascii = bytes.trim_ascii_start().starts_with(b"solid") && !binary_stl_length_matches(bytes);
    if !ascii && !binary_stl_length_matches(bytes) {
        return Err(format!(
            "not an STL: {} bytes is neither ASCII STL nor a binary STL of the triangle count \
             its header gives",
            bytes.len()
        ));
    }
    let mesh = stl_io::read_stl(&mut std::io::Cursor::new(bytes)).map_err(|e| e.to_string())?;
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| Point::new(Real::from(v[0]), Real::from(v[1]), Real::from(v[2])))
        .collect();
    let triangles = mesh
        .faces
        .iter()
        .map(|f| {
            Ok([
                index(f.vertices[0])?,
                index(f.vertices[1])?,
                index(f.vertices[2])?,
            ])
        })
        .collect::<Result<_, String>>()?;
    Ok(MeshData {
        vertices,
        triangles,
    })
}

/// Whether `bytes` is as long as a binary STL of the triangle count at bytes 80..84.
fn binary_stl_length_matches(bytes: &[u8]) -> bool {
    let Some(count) = bytes.get(80..84) else {
        return false;
    };
    let count = u64::from(u32::from_le_bytes([count[0], count[1], count[2], count[3]]));
    bytes.len() as u64 == 84 + 50 * count
}

fn read_obj(bytes: &[u8]) -> Result<MeshData, String> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    // Materials do not matter to contact: a `mtllib` is not opened.
    let (models, _) = tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| format!("not a Wavefront OBJ: {e}"))?;
    let mut mesh = MeshData {
        vertices: Vec::new(),
        triangles: Vec::new(),
    };
    for model in models {
        let offset = mesh.vertices.len();
        let m = model.mesh;
        mesh.vertices.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Point::new(Real::from(p[0]), Real::from(p[1]), Real::from(p[2]))),
        );
        for t in m.indices.chunks_exact(3) {
            let at = |i: u32| index(offset + i as usize);
            mesh.triangles.push([at(t[0])?, at(t[1])?, at(t[2])?]);
        }
    }
    Ok(mesh)
}

/// A mesh read, or why it could not be.
type MeshRead = Result<Arc<MeshData>, String>;

/// The meshes a simulator has read, by resolved path, with why each that failed did; shared by
/// the simulator's clones (so a recording's trials read each mesh once).
#[derive(Debug, Clone, Default)]
pub(crate) struct MeshLibrary {
    /// The folder relative `mesh_uri`s are resolved against.
    folder: Option<PathBuf>,
    cache: Arc<Mutex<BTreeMap<PathBuf, MeshRead>>>,
}

impl MeshLibrary {
    pub(crate) fn new(folder: Option<&Path>) -> MeshLibrary {
        MeshLibrary {
            folder: folder.map(absolute),
            cache: Arc::default(),
        }
    }

    /// The mesh `uri` names, read once, or why it cannot be (`path: what`).
    pub(crate) fn get(&self, uri: &str) -> Result<Arc<MeshData>, String> {
        let path = resolve(uri, self.folder.as_deref())?;
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        cache
            .entry(path.clone())
            .or_insert_with(|| {
                read(&path)
                    .map(Arc::new)
                    .map_err(|what| format!("{}: {what}", path.display()))
            })
            .clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uris_resolve_against_the_folder_and_relative_paths_come_back() {
        let folder = Path::new("/data/bags/session-0");
        assert_eq!(
            resolve("../../meshes/mug.stl", Some(folder)).unwrap(),
            Path::new("/data/meshes/mug.stl")
        );
        assert_eq!(
            resolve("file:///srv/m.obj", Some(folder)).unwrap(),
            Path::new("/srv/m.obj")
        );
        assert_eq!(
            resolve("/srv/./m.obj", None).unwrap(),
            Path::new("/srv/m.obj")
        );
        assert!(resolve("mug.stl", None).unwrap_err().contains("relative"));
        assert!(resolve("https://x/m.stl", Some(folder)).is_err());
        assert!(resolve("", Some(folder)).is_err());
        assert!(resolve("package://nopkg", Some(folder)).is_err());
        let target = Path::new("/data/meshes/mug.stl");
        let rel = relative_to(target, folder);
        assert_eq!(rel, Path::new("../../meshes/mug.stl"));
        assert_eq!(
            resolve(rel.to_str().unwrap(), Some(folder)).unwrap(),
            target
        );
    }

    #[test]
    fn hostile_mesh_files_are_refused_by_name() {
        // A binary STL whose count says 2³¹ triangles.
        let mut lie = vec![0u8; 84 + 50];
        lie[80..84].copy_from_slice(&(1u32 << 31).to_le_bytes());
        assert!(read_stl(&lie).unwrap_err().contains("not an STL"));
        assert!(read_stl(b"").is_err());
        assert!(read_obj(b"v 0 0 0\nf 1 2 3\n").is_err());
        assert!(read_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").is_ok());
        // A binary STL of one triangle whose header begins with "solid", as some exporters
        // write them.
        let mut one = vec![0u8; 84 + 50];
        one[..5].copy_from_slice(b"solid");
        one[80..84].copy_from_slice(&1u32.to_le_bytes());
        for (k, v) in [1.0f32, 0.0, 0.0, 0.0, 1.0, 0.0].iter().enumerate() {
            let at = 84 + 12 + 12 + 4 * k;
            one[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
        let mesh = read_stl(&one).unwrap();
        assert_eq!(mesh.triangles.len(), 1);
    }
}

//! The files a composed scene and its job name: resolved as the composition reads them and
//! relative to the folders they are written in.

use std::path::{Component, Path, PathBuf};

use crate::author::{AuthorOptions, PartSource};
use crate::robot::RobotModel;

/// A path made absolute and free of `.` and `..`, symbolic links resolved in the part of it
/// that exists.
fn resolved(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut existing = absolute.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(real) = existing.canonicalize() {
            let mut out = real;
            for part in rest.iter().rev() {
                match part {
                    Component::ParentDir => {
                        out.pop();
                    }
                    Component::CurDir => {}
                    other => out.push(other.as_os_str()),
                }
            }
            return out;
        }
        match (existing.parent(), existing.components().next_back()) {
            (Some(parent), Some(last)) => {
                rest.push(last);
                existing = parent;
            }
            _ => return absolute,
        }
    }
}

/// `target` relative to `folder` (both absolute and resolved), with `/` separators; the
/// absolute target where they share no root.
pub fn relative_path(folder: &Path, target: &Path) -> String {
    let from: Vec<Component> = folder.components().collect();
    let to: Vec<Component> = target.components().collect();
    let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
    let path = if common == 0 {
        target.to_path_buf()
    } else {
        let mut out = PathBuf::new();
        for _ in common..from.len() {
            out.push("..");
        }
        for part in &to[common..] {
            out.push(part.as_os_str());
        }
        out
    };
    let text = path.to_string_lossy().into_owned();
    if cfg!(windows) {
        text.replace('\\', "/")
    } else {
        text
    }
}

/// The files a scene and its job name: as written (the job relative to the scene's folder,
/// the part's mesh too; the CAD path and a URDF arm relative to the job's folder) and as the
/// composition reads them (absolute, so that they resolve before the folders exist).
pub(in crate::author) struct Files {
    pub scene_file: PathBuf,
    pub job_file: PathBuf,
    pub job_written: String,
    pub path_written: String,
    pub path_absolute: String,
    pub mesh_written: String,
    pub mesh_absolute: String,
    /// The arm: a built-in name as it is, a URDF file relative to the job's folder ...
    pub arm_written: String,
    /// ... and absolute.
    pub arm_absolute: String,
}

impl Files {
    pub fn new(options: &AuthorOptions, model: &RobotModel) -> Self {
        let folder_of = |file: &Path| file.parent().map(Path::to_path_buf).unwrap_or_default();
        let scene_file = resolved(&options.scene_file);
        let job_file = resolved(&options.job_file);
        let (scene_folder, job_folder) = (folder_of(&scene_file), folder_of(&job_file));
        let both = |folder: &Path, file: &Path| {
            let absolute = resolved(file);
            (
                relative_path(folder, &absolute),
                absolute.display().to_string(),
            )
        };
        let (path_written, path_absolute) = both(&job_folder, &options.path_file);
        let (mesh_written, mesh_absolute) = match &options.part {
            PartSource::Mesh { file } => both(&scene_folder, file),
            _ => (String::new(), String::new()),
        };
        let (arm_written, arm_absolute) = if RobotModel::builtin(&options.robot).is_ok() {
            (model.name.clone(), model.name.clone())
        } else {
            both(&job_folder, Path::new(&options.robot))
        };
        Self {
            job_written: relative_path(&scene_folder, &job_file),
            scene_file,
            job_file,
            path_written,
            path_absolute,
            mesh_written,
            mesh_absolute,
            arm_written,
            arm_absolute,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_climb_out_of_the_scene_folder() {
        assert_eq!(
            relative_path(
                Path::new("/a/b/out"),
                Path::new("/a/b/scenes/paths/square30.toml")
            ),
            "../scenes/paths/square30.toml"
        );
        assert_eq!(
            relative_path(Path::new("/a/b"), Path::new("/a/b/part.stl")),
            "part.stl"
        );
    }
}

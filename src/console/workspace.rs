//! The job's folder: the console reads and writes files only inside it. A name the page
//! sends must be relative, without `..`, and must resolve (links followed) inside the folder.

use std::path::{Component, Path, PathBuf};

use super::ConsoleError;

/// The folder every file the console reads or writes lies in.
#[derive(Debug, Clone)]
pub struct Workspace {
    folder: PathBuf,
}

impl Workspace {
    /// The workspace of `folder` (made absolute and canonical).
    pub fn new(folder: &Path) -> Result<Workspace, ConsoleError> {
        let folder = folder.canonicalize().map_err(|e| ConsoleError::File {
            file: folder.display().to_string(),
            detail: format!("not a folder the console can use: {e}"),
        })?;
        Ok(Workspace { folder })
    }

    /// The folder.
    pub fn folder(&self) -> &Path {
        &self.folder
    }

    /// `name` (relative to the folder) as a path inside it, for reading (it must exist) or
    /// writing (its parent must exist). Absolute names, `..`, and links that lead outside are
    /// refused.
    pub fn resolve(&self, name: &str, must_exist: bool) -> Result<PathBuf, ConsoleError> {
        let outside = || ConsoleError::OutsideFolder {
            file: name.to_owned(),
            folder: self.folder.clone(),
        };
        let relative = Path::new(name);
        if name.trim().is_empty() {
            return Err(ConsoleError::BadRequest(
                "an empty file name: accepted a relative path inside the job's folder".into(),
            ));
        }
        if !relative
            .components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
        {
            return Err(outside());
        }
        let joined = self.folder.join(relative);
        let real = if must_exist {
            joined.canonicalize().map_err(|e| ConsoleError::File {
                file: name.to_owned(),
                detail: format!("cannot be read: {e}"),
            })?
        } else {
            let parent = joined.parent().ok_or_else(outside)?;
            let file_name = joined.file_name().ok_or_else(outside)?;
            let parent = parent.canonicalize().map_err(|e| ConsoleError::File {
                file: name.to_owned(),
                detail: format!("its folder does not exist: {e}"),
            })?;
            let target = parent.join(file_name);
            // An existing link is followed: it must stay inside too.
            match target.canonicalize() {
                Ok(real) => real,
                Err(_) => target,
            }
        };
        if real.starts_with(&self.folder) {
            Ok(real)
        } else {
            Err(outside())
        }
    }

    /// `file` (inside the folder) as the name the page shows, relative to the folder.
    pub fn name_of(&self, file: &Path) -> String {
        let real = file.canonicalize().unwrap_or_else(|_| file.to_path_buf());
        match real.strip_prefix(&self.folder) {
            Ok(relative) => relative.display().to_string(),
            Err(_) => file.display().to_string(),
        }
    }

    /// The TOML and DXF files under the folder (three levels deep at most), by name: the
    /// page's list of CAD paths (TOML or DXF drawings) and jobs to pick from.
    pub fn path_and_job_files(&self) -> Vec<String> {
        let mut found = Vec::new();
        collect_files(&self.folder, 0, &mut found);
        let mut names: Vec<String> = found.iter().map(|f| self.name_of(f)).collect();
        names.sort();
        names
    }
}

/// The most files the page's lists show (a folder far larger than a job's is cut there).
const MAX_LISTED_FILES: usize = 500;

fn collect_files(folder: &Path, depth: usize, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(folder) else {
        return;
    };
    for entry in entries.flatten() {
        if found.len() >= MAX_LISTED_FILES {
            return;
        }
        let path = entry.path();
        if path.is_dir() && depth < 3 {
            collect_files(&path, depth + 1, found);
        } else if path
            .extension()
            .is_some_and(|e| e == "toml" || e.eq_ignore_ascii_case("dxf"))
        {
            found.push(path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_that_could_leave_the_folder_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("paths")).unwrap();
        std::fs::write(dir.path().join("paths/a.toml"), "x").unwrap();
        std::fs::write(dir.path().join("paths/b.DXF"), "x").unwrap();
        std::fs::write(dir.path().join("paths/c.png"), "x").unwrap();
        let workspace = Workspace::new(dir.path()).unwrap();
        assert!(workspace.resolve("paths/a.toml", true).is_ok());
        assert!(workspace.resolve("./paths/a.toml", true).is_ok());
        assert!(workspace.resolve("jobs.toml", false).is_ok());
        for bad in ["../a.toml", "paths/../../a.toml", "/etc/passwd"] {
            let error = workspace.resolve(bad, true).unwrap_err();
            assert!(
                matches!(error, ConsoleError::OutsideFolder { .. }),
                "{bad}: {error}"
            );
            assert!(error.to_string().contains("outside the job's folder"));
        }
        assert!(workspace.resolve("missing/x.toml", false).is_err());
        assert!(workspace.resolve("", false).is_err());
        assert_eq!(
            workspace.path_and_job_files(),
            vec!["paths/a.toml".to_string(), "paths/b.DXF".to_string()]
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_link_that_leads_outside_is_refused() {
        let outside = tempfile::tempdir().unwrap();
        std::fs::write(outside.path().join("secret.toml"), "x").unwrap();
        let dir = tempfile::tempdir().unwrap();
        std::os::unix::fs::symlink(
            outside.path().join("secret.toml"),
            dir.path().join("l.toml"),
        )
        .unwrap();
        let workspace = Workspace::new(dir.path()).unwrap();
        assert!(matches!(
            workspace.resolve("l.toml", true),
            Err(ConsoleError::OutsideFolder { .. })
        ));
        assert!(matches!(
            workspace.resolve("l.toml", false),
            Err(ConsoleError::OutsideFolder { .. })
        ));
    }
}

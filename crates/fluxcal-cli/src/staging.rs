//! Multi-file outputs (simulated sessions, reports) are written into a staging directory beside
//! the destination and moved into place only when complete, so a failed run leaves nothing behind
//! and an existing file is replaced only with `--force`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

/// A staging directory for the files of one output directory.
pub struct Staging {
    dir: tempfile::TempDir,
    /// A signal while the files are written only stops the run at [`Staging::commit`], so the
    /// staging directory is removed.
    _graceful: crate::interrupt::Graceful,
    destination: PathBuf,
    force: bool,
}

impl Staging {
    /// Prepares to write into `destination` (created if missing).
    pub fn new(destination: &Path, force: bool) -> Result<Staging> {
        let parent = check_destination(destination)?;
        let graceful = crate::interrupt::Graceful::new();
        crate::stale::remove_stale(&parent);
        let prefix = crate::stale::staging_prefix();
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix);
        // Renamed into place, the staging directory becomes the output directory: it gets the
        // permissions `mkdir` gives (0777 less the umask), not a temporary's 0700.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o777));
        }
        let dir = builder.tempdir_in(&parent).with_context(|| {
            format!("cannot create a staging directory in {}", parent.display())
        })?;
        Ok(Staging {
            dir,
            _graceful: graceful,
            destination: destination.to_path_buf(),
            force,
        })
    }

    /// Where to write the files now.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Where the staged files will be once committed; refuses, as [`Staging::commit`] would,
    /// when one exists and `--force` was not given. For the `wrote` lines printed before the
    /// commit.
    pub fn planned(&self) -> Result<Vec<PathBuf>> {
        Ok(self.moves()?.into_iter().map(|(_, to)| to).collect())
    }

    fn moves(&self) -> Result<Vec<(PathBuf, PathBuf)>> {
        let files = list_files(self.dir.path())?;
        let moves: Vec<(PathBuf, PathBuf)> = files
            .into_iter()
            .map(|f| {
                let to = self
                    .destination
                    .join(f.strip_prefix(self.dir.path()).unwrap_or(&f));
                (f, to)
            })
            .collect();
        if !self.force
            && let Some((_, existing)) = moves.iter().find(|(_, t)| t.exists())
        {
            bail!(
                "{} exists; pass --force to overwrite it",
                existing.display()
            );
        }
        Ok(moves)
    }

    /// Moves every staged file (recursively) into the destination: a destination that does not
    /// exist yet is the staging directory renamed, at once, so no kill leaves part of it. Refuses,
    /// before moving anything, when a file exists there and `--force` was not given, when a signal
    /// arrived, or when standard output lost the summary ([`crate::terminal::printed`]).
    pub fn commit(self) -> Result<Vec<PathBuf>> {
        crate::interrupt::check()?;
        let moves = self.moves()?;
        crate::terminal::printed()?;
        let targets = moves.iter().map(|(_, to)| to.clone()).collect();
        if !self.destination.exists() && std::fs::rename(self.dir.path(), &self.destination).is_ok()
        {
            return Ok(targets);
        }
        for (from, to) in &moves {
            if let Some(dir) = to.parent() {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create {}", dir.display()))?;
            }
            std::fs::rename(from, to).with_context(|| format!("cannot write {}", to.display()))?;
        }
        Ok(targets)
    }
}

/// Checks, before any work, that `destination` can become an output directory: not a file, and
/// its parent exists. Returns the parent (where staging happens).
pub fn check_destination(destination: &Path) -> Result<PathBuf> {
    if destination.exists() && !destination.is_dir() {
        bail!(
            "{} exists and is not a directory; name a directory for the output",
            destination.display()
        );
    }
    let parent = match destination.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !parent.is_dir() {
        bail!(
            "{}: directory {} does not exist",
            destination.display(),
            parent.display()
        );
    }
    Ok(parent)
}

fn list_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in
            std::fs::read_dir(&d).with_context(|| format!("cannot read {}", d.display()))?
        {
            let path = entry?.path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push(path);
            }
        }
    }
    out.sort();
    Ok(out)
}

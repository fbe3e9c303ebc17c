//! Networks on disk: where a network's config and weights live ([`WeightsPath`]), how they
//! are written (through temporary files) and read back, and the check a config passes before
//! a network is built from it ([`NetworkConfig`]).

use std::path::{Path, PathBuf};

use burn::config::Config;
use burn::module::Module;

use crate::core::error::PerceptionError;

/// Where a network lives: `DIR/NAME.json` (its config) and `DIR/NAME.bpk` (its weights).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WeightsPath {
    /// Folder.
    pub dir: PathBuf,
    /// File stem.
    pub name: String,
}

fn not_found(path: &Path) -> PerceptionError {
    PerceptionError::Io {
        path: path.to_owned(),
        source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
    }
}

/// Renames `from` to `to`.
pub(crate) fn rename(from: &Path, to: &Path) -> Result<(), PerceptionError> {
    std::fs::rename(from, to).map_err(|source| PerceptionError::Io {
        path: to.to_owned(),
        source,
    })
}

/// Writes `model`'s parameters to `path` through a temporary file.
pub(crate) fn save_module<M: Module>(path: &Path, model: M) -> Result<(), PerceptionError> {
    let tmp = path.with_extension("partial");
    model.save_file(&tmp).map_err(|e| PerceptionError::Format {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    rename(&tmp, path)
}

/// Reads the parameters at `path` into `fresh`, which must have the same structure.
pub(crate) fn load_module<M: Module>(path: &Path, fresh: M) -> Result<M, PerceptionError> {
    if !path.is_file() {
        return Err(not_found(path));
    }
    let record = burn::store::ModuleRecord::load(path).map_err(|e| PerceptionError::Format {
        path: path.to_owned(),
        reason: format!("not a weights file: {e}"),
    })?;
    fresh
        .try_load_record(record)
        .map_err(|e| PerceptionError::Format {
            path: path.to_owned(),
            reason: format!("does not fit its config: {e}"),
        })
}

impl WeightsPath {
    /// `dir/name.{json,bpk}`.
    pub fn new(dir: impl Into<PathBuf>, name: &str) -> Self {
        Self {
            dir: dir.into(),
            name: name.to_owned(),
        }
    }

    /// The config file.
    pub fn config(&self) -> PathBuf {
        self.dir.join(format!("{}.json", self.name))
    }

    /// The weights file.
    pub fn weights(&self) -> PathBuf {
        self.dir.join(format!("{}.bpk", self.name))
    }

    /// Whether both files exist.
    pub fn exists(&self) -> bool {
        self.config().is_file() && self.weights().is_file()
    }

    /// Writes `model` and `config`, each through a temporary file so that a crash never
    /// leaves a half-written file under the final name.
    pub fn save<C: Config, M: Module>(&self, config: &C, model: M) -> Result<(), PerceptionError> {
        std::fs::create_dir_all(&self.dir).map_err(|source| PerceptionError::Io {
            path: self.dir.clone(),
            source,
        })?;
        save_module(&self.weights(), model)?;
        self.save_config(config)
    }

    /// Writes `config` alone, through a temporary file, leaving the weights file as it is.
    pub fn save_config<C: Config>(&self, config: &C) -> Result<(), PerceptionError> {
        let cfg = self.config();
        let tmp = cfg.with_extension("partial");
        config.save(&tmp).map_err(|source| PerceptionError::Io {
            path: cfg.clone(),
            source,
        })?;
        rename(&tmp, &cfg)
    }

    /// Reads the config, builds the network with `init` and loads the weights into it. A
    /// missing file, a config that does not parse and weights that do not fit the config are
    /// errors naming the file.
    pub fn load<C: NetworkConfig, M: Module>(
        &self,
        init: impl FnOnce(&C) -> M,
    ) -> Result<(C, M), PerceptionError> {
        let cfg = self.config();
        if !cfg.is_file() {
            return Err(not_found(&cfg));
        }
        let config = C::load(&cfg).map_err(|e| PerceptionError::Format {
            path: cfg.clone(),
            reason: format!("not a config of this network: {e}"),
        })?;
        config.check().map_err(|reason| PerceptionError::Format {
            path: cfg.clone(),
            reason: format!("a network that cannot be built: {reason}"),
        })?;
        let model = load_module(&self.weights(), init(&config))?;
        Ok((config, model))
    }
}

/// A network's config as loaded from a weights folder: checked before the network is built,
/// so that a damaged file is an error naming it rather than a panic inside Burn.
pub trait NetworkConfig: Config {
    /// Why no network can be built from this config, if none can.
    fn check(&self) -> Result<(), String> {
        Ok(())
    }
}

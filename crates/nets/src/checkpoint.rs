//! Training checkpoints shared by every training loop: a folder with the module's burnpack
//! record (`model.bpk`, which keeps the parameter ids the optimizer state is keyed by), the
//! optimizer state (`optimizer.bpk`) and a JSON state, replaced as a whole so that an
//! interruption leaves either the old or the new checkpoint, never a mix.

use std::path::Path;

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// Writes the checkpoint `ckpt`. `valid` is the training module's `valid()` copy: that folds
/// BatchNorm's pending running-statistics update into its value (a record of the module
/// itself would miss the last step's update). Errors name the path that failed.
pub fn save<M: Module, S: Serialize>(
    valid: &M,
    optim: &ModuleOptimizer,
    state: &S,
    ckpt: &Path,
) -> Result<(), String> {
    let at = |p: &Path, e: &dyn std::fmt::Display| format!("{}: {e}", p.display());
    let tmp = ckpt.with_extension("tmp");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| at(&tmp, &e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| at(&tmp, &e))?;
    valid
        .clone()
        .save_file(tmp.join("model.bpk"))
        .map_err(|e| at(&tmp, &e))?;
    optim
        .save(tmp.join("optimizer.bpk"))
        .map_err(|e| at(&tmp, &e))?;
    let sp = tmp.join("state.json");
    std::fs::write(
        &sp,
        serde_json::to_string_pretty(state).expect("serialisable"),
    )
    .map_err(|e| at(&sp, &e))?;
    let old = ckpt.with_extension("old");
    if ckpt.exists() {
        let _ = std::fs::remove_dir_all(&old);
        std::fs::rename(ckpt, &old).map_err(|e| at(ckpt, &e))?;
    }
    std::fs::rename(&tmp, ckpt).map_err(|e| at(ckpt, &e))?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// Restores a checkpoint written by [`save`]: the network and optimizer state, and the JSON
/// state, which `same_run` must accept (a run resumed with other settings is refused).
pub fn restore<M: Module, S: DeserializeOwned>(
    net: M,
    optim: ModuleOptimizer,
    ckpt: &Path,
    same_run: impl FnOnce(&S) -> bool,
) -> Result<(M, ModuleOptimizer, S), String> {
    let at = |p: &Path, e: &dyn std::fmt::Display| format!("{}: {e}", p.display());
    let sp = ckpt.join("state.json");
    let text = std::fs::read_to_string(&sp).map_err(|e| at(&sp, &e))?;
    let state: S = serde_json::from_str(&text).map_err(|e| at(&sp, &e))?;
    if !same_run(&state) {
        return Err(at(
            &sp,
            &"this run was started with another preset or other settings; use another --out or the same options",
        ));
    }
    // The burnpack record keeps the parameter ids the optimizer state is keyed by.
    let mp = ckpt.join("model.bpk");
    let net = net.try_load_file(&mp).map_err(|e| at(&mp, &e))?;
    let optim = optim
        .load(ckpt.join("optimizer.bpk"))
        .map_err(|e| at(ckpt, &e))?;
    Ok((net, optim, state))
}

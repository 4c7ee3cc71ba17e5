//! `egomocap import official`: the official EgoWholeMocap checkpoints as egomocap model
//! folders (docs/official-checkpoints.md).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use egomocap_nets::official::body::{self, OfficialBody, GRID_FILE};

use crate::args::ImportOfficialArgs;
use crate::bad_input;
use crate::io::write_atomic;

pub fn run(args: &ImportOfficialArgs) -> Result<()> {
    // Refused before anything is written: a folder with only some of what was asked for
    // would look like a finished import.
    let refused = [
        (
            &args.diffusion,
            "the official denoiser (diffusion_denoiser.pth)",
        ),
        (
            &args.hand_detector,
            "the official HRNet-W32 hand detector (hand_detection.pth)",
        ),
    ];
    if let Some((Some(file), what)) = refused.iter().find(|(f, _)| f.is_some()) {
        return Err(bad_input!(
            "{}: importing {what} is not implemented yet (docs/official-checkpoints.md); \
             import --body alone",
            file.display()
        ));
    }
    let device = egomocap_nets::compute::device();
    let imported = body::import(&args.body, args.heads, &device).map_err(|e| bad_input!("{e}"))?;
    let dir = args.out.join("body");
    write_body(&imported, &args.body, &dir)?;
    let r = &imported.report;
    eprintln!(
        "wrote {} ({} tensors used, {} skipped as the official forward does; `egomocap predict \
         body --weights {}`)",
        dir.display(),
        r.used,
        r.skipped.len(),
        dir.display()
    );
    if !r.unknown.is_empty() {
        eprintln!(
            "warning: {} keys this importer does not know were not read: {}",
            r.unknown.len(),
            r.unknown.join(", ")
        );
    }
    Ok(())
}

/// Writes the model folder: weights, sampling grid and card first, `config.json` last, so
/// that an interrupted import leaves no folder that loads.
fn write_body(imported: &OfficialBody, source: &Path, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating folder {dir:?}"))?;
    let _ = std::fs::remove_file(dir.join("config.json"));
    egomocap_nets::train::save_weights(&imported.net, &dir.join("model.safetensors"))?;
    let grid = ndarray::Array4::from_shape_vec(imported.grid_shape, imported.grid.clone())
        .expect("the grid has its shape's length");
    write_atomic(&dir.join(GRID_FILE), |tmp| {
        ndarray_npy::write_npy(tmp, &grid).with_context(|| format!("writing {tmp:?}"))
    })?;
    let card = card(imported, source);
    write_atomic(&dir.join("MODEL_CARD.md"), |tmp| {
        Ok(std::fs::write(tmp, &card)?)
    })?;
    let config = serde_json::to_string_pretty(&imported.config)? + "\n";
    write_atomic(&dir.join("config.json"), |tmp| {
        Ok(std::fs::write(tmp, &config)?)
    })
}

/// The model card of an imported body network: where it came from and what was done to it.
fn card(imported: &OfficialBody, source: &Path) -> String {
    let c = &imported.config;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# {} — the official EgoWholeMocap FisheyeViT, imported\n",
        c.name
    );
    let _ = writeln!(
        s,
        "Imported by `egomocap import official` from `{}` (docs/official-checkpoints.md). \
         FisheyeViT with the pixel-aligned 3D heatmap head as the official network computes \
         it: the checkpoint's own sampling grid (`{GRID_FILE}`, §2.1), the class slot of \
         `pos_embed` added to every token, `keypoint_head.final_conv` unused, a float64 \
         soft-argmax, HM uncertainty with σ = 3 voxels.\n",
        source.display()
    );
    let _ = writeln!(
        s,
        "Sizes read from the checkpoint: width {}, {} blocks, {} heads ({}), MLP {}, \
         deconvolutions {:?}, {} parameters.\n",
        c.width,
        c.depth,
        c.heads,
        imported.heads_from,
        c.mlp,
        match &c.head {
            egomocap_nets::HeadConfig::Heatmap {
                deconv_channels, ..
            } => deconv_channels.clone(),
            egomocap_nets::HeadConfig::Mlp { .. } => Vec::new(),
        },
        imported.parameters
    );
    let r = &imported.report;
    let _ = writeln!(s, "Tensors used: {}. Skipped:", r.used);
    for (key, why) in &r.skipped {
        let _ = writeln!(s, "- `{key}`: {why}");
    }
    if r.unknown.is_empty() {
        let _ = writeln!(s, "\nNo unknown keys.");
    } else {
        let _ = writeln!(s, "\nUnknown keys, not read:");
        for key in &r.unknown {
            let _ = writeln!(s, "- `{key}`");
        }
    }
    s
}

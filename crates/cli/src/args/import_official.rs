//! `egomocap import official`.

use std::path::PathBuf;

use clap::Args;

#[derive(Debug, Args)]
pub struct ImportOfficialArgs {
    /// The official body network, `checkpoints/fisheyevit.pth` (FisheyeViT + the pixel-aligned
    /// 3D heatmap head). Its sampling grid, widths and depths are read from the file.
    #[arg(long, value_name = "fisheyevit.pth")]
    pub body: PathBuf,
    /// The official motion prior, `diffusion_denoiser.pth`: not imported yet (the command says
    /// so and stops; docs/official-checkpoints.md).
    #[arg(long, value_name = "diffusion_denoiser.pth")]
    pub diffusion: Option<PathBuf>,
    /// The official hand detector, `hand_detection.pth` (HRNet-W32): not imported yet (the
    /// command says so and stops; docs/official-checkpoints.md).
    #[arg(long, value_name = "hand_detection.pth")]
    pub hand_detector: Option<PathBuf>,
    /// Attention heads of the body network's ViT, which no tensor shape records; default:
    /// the `num_heads` of the checkpoint's `meta.config`, else width / 64 (12 for the official
    /// 768-wide network).
    #[arg(long, value_name = "N")]
    pub heads: Option<usize>,
    /// The folder to write: `body/` in it holds config.json, model.safetensors, the sampling
    /// grid (patches_2d.npy) and MODEL_CARD.md, which `predict body --weights DIR/body` takes.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

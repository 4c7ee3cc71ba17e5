//! `egomocap import`: networks trained elsewhere, converted into egomocap's run folders.

use clap::Subcommand;

use super::ImportOfficialArgs;

#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// The official EgoWholeMocap checkpoints (`torch.save` files of the public
    /// implementation, read without Python): `fisheyevit.pth` becomes a body-network folder
    /// that `predict body --weights DIR` takes (docs/official-checkpoints.md).
    Official(ImportOfficialArgs),
}

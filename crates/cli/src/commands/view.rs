//! `egomocap view`: a pose file drawn over the frames it was predicted from.

use anyhow::Result;

use crate::args::ViewArgs;

pub fn run(args: &ViewArgs) -> Result<()> {
    let w = crate::sheet::write(args)?;
    if let (Some(n), Some(dir)) = (w.each, &args.each) {
        eprintln!("wrote {n} pictures to {}", dir.display());
    }
    eprintln!(
        "wrote {} ({} frames, camera {})",
        args.out.display(),
        w.tiles,
        w.camera_name
    );
    Ok(())
}

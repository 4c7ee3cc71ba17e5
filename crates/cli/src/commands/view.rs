//! `egomocap view`: a pose file drawn over the frames it was predicted from.

use anyhow::Result;

use crate::args::ViewArgs;

pub fn run(args: &ViewArgs) -> Result<()> {
    let (tiles, camera_name) = crate::io::write_pose_sheet(args)?;
    eprintln!(
        "wrote {} ({tiles} frames, camera {camera_name})",
        args.out.display()
    );
    Ok(())
}

#!/usr/bin/env python3
"""A full-size random-weight `fisheyevit.pth` and its expected outputs, for the import check that
runs only where torch is installed (issue 50; docs/official-checkpoints.md).

It uses the PyTorch transcription of scripts/official-fixtures.py at the official widths (768
wide, 12 blocks, 12 heads, deconvolutions 768 -> 1024 -> 960), with weights drawn from a seed
that the committed fixtures do not use, and writes into --out:

- fisheyevit.pth: mmcv layout, 164 keys, about 460 MB (not committed);
- input_rgb.npy: the 256² uint8 network input;
- joints.npy, voxel.npy, hm.npy: the expected outputs, evaluated in float64 from the float32
  weights and input (the official formulas' exact values).

Then, from the repository root:

    EGOMOCAP_OFFICIAL_FULL=DIR cargo test --release -p egomocap-nets --test official_body

runs `full_size_random_weights_import_within_1_mm`, which is skipped without the variable.
"""

import argparse
import copy
import importlib.util
import os
import sys

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("fixtures", os.path.join(HERE, "official-fixtures.py"))
fx = importlib.util.module_from_spec(spec)
spec.loader.exec_module(fx)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--calibration", default=None)
    ap.add_argument("--seed", type=int, default=2050)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    os.makedirs(a.out, exist_ok=True)
    cam = fx.Camera(fx.find_calibration(a.calibration))
    grid, _ = fx.patch_grid(cam)
    net = fx.BodyNet(fx.FULL_BODY, grid).eval()
    # The fixtures' BatchNorm scales for the two deconvolution stages, so that the logits span
    # a few units (a softmax over 64³ voxels that is neither flat nor one voxel).
    fx.randomise(net, torch.Generator().manual_seed(a.seed), {
        "backbone.pos_embed": (0.0, 0.5),
        "keypoint_head.deconv.1.weight": (1.0, 0.2), "keypoint_head.deconv.1.bias": (0.0, 0.2),
        "keypoint_head.deconv.4.weight": (1.5, 0.3), "keypoint_head.deconv.4.bias": (0.0, 0.5),
    })
    img = fx.body_input_image(a.seed + 1)
    x = fx.normalise_image(img)
    net64 = copy.deepcopy(net).double()
    with torch.no_grad():
        out = fx.run_body(net64, cam, x.double())
        o32 = fx.run_body(net, cam, x, with_uncertainty=False)
    meta = dict(note="egomocap full-size random-weight check (scripts/official-full-size.py)",
                config=f"model = dict(backbone=dict(type='UndistortViT', num_heads={fx.FULL_BODY['num_heads']}))",
                epoch=0, iter=0)
    torch.save(fx.mmcv_checkpoint(net.state_dict(), meta), os.path.join(a.out, "fisheyevit.pth"))
    np.save(os.path.join(a.out, "input_rgb.npy"), img)
    np.save(os.path.join(a.out, "joints.npy"), out["joints"].numpy())
    np.save(os.path.join(a.out, "voxel.npy"), out["voxel"].numpy())
    np.save(os.path.join(a.out, "hm.npy"), out["hm"].numpy())
    lg = out["logits"]
    v = out["voxel"][0]
    print(f"wrote {a.out}: logits 0..{lg.max():.2f}, {100 * (lg > 0).double().mean():.0f} % > 0; "
          f"voxel x {v[:, 0].min():.2f}..{v[:, 0].max():.2f}, y {v[:, 1].min():.2f}..{v[:, 1].max():.2f}, "
          f"z {v[:, 2].min():.2f}..{v[:, 2].max():.2f}; torch float32 joints "
          f"{1000 * (o32['joints'].double() - out['joints']).abs().max():.3f} mm from float64")


if __name__ == "__main__":
    sys.exit(main())

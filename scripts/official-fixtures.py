#!/usr/bin/env python3
"""Parity fixtures for importing the official EgoWholeMocap checkpoints (issue 50).

A PyTorch transcription, written for egomocap from reference-method.md (../shared/docs/; its
sections are named at each function), of the three official networks the demo runs:

- the FisheyeViT body network end to end: the fisheye -> tangent-patch sampling from the
  `patches_2d` grid buffer (§2.2-2.4), patch embedding, the pre-norm ViT, `last_norm`, the
  deconvolution head with BatchNorm in eval mode, the 3D heatmap layout, the soft-argmax, the
  3D joints through the camera model and the uncertainty "HM" (§1.2, §2, §3);
- the hand detector's keypoint head and its 2D soft-argmax decoding (§4.1-4.2); the HRNet-W32
  backbone is left out (docs/official-checkpoints.md says why), its output is an input here;
- the EDGE-style `MotionCondDenoiser` (§5.4), one denoising step of the guided sampling loop and
  the confidence blend (§5.3, §5.6), with the schedule buffers of §5.5.

The module attribute names (hence the state-dict keys) are the official ones, read from the
official source; the code is egomocap's own. Each network gets seeded random weights at reduced
widths with the official depth structure and key names, and is written with torch.save the way
mmcv writes a checkpoint (`{'meta': {...}, 'state_dict': OrderedDict(...)}`), beside its inputs and the outputs
this transcription computes from them (.npy) and a manifest (manifest.json). egomocap's importer
reads the .pth files by key name and must reproduce the outputs.

Usage (from the repository root; numpy and torch, CPU is enough):

    python3 scripts/official-fixtures.py                 # writes crates/nets/tests/fixtures/official/
    python3 scripts/official-fixtures.py --check          # recompute and compare with the files there
    python3 scripts/official-fixtures.py --time-full      # full-size random-weight FisheyeViT timing

Deterministic: fixed seeds and orders. Running it again rewrites the same .npy bytes and the
same tensors; torch.save's archives differ only in their `.data/serialization_id` record.
"""

import argparse
import collections
import copy
import hashlib
import json
import math
import os
import sys
import time

try:
    import numpy as np
except ImportError:
    sys.exit("numpy is missing: pip install numpy")
try:
    import torch
    import torch.nn as nn
    import torch.nn.functional as F
except ImportError:
    sys.exit("torch is missing: pip install torch")

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
OUT = os.path.join(ROOT, "crates", "nets", "tests", "fixtures", "official")
CALIBRATION_CANDIDATES = [
    os.path.join(ROOT, "..", "shared", "data", "calibration", "fisheye.calibration_01_12.json"),
    "/work/shared/data/calibration/fisheye.calibration_01_12.json",
]

# ---------------------------------------------------------------------------------------------
# Configurations. FULL is the official one (reference-method §2.1, §3.1, §4.1, §5.4); REDUCED is
# the fixtures': narrower everywhere, the same depth structure.
# ---------------------------------------------------------------------------------------------

FULL_BODY = dict(embed_dim=768, depth=12, num_heads=12, mlp_ratio=4, deconv=(1024, 960),
                 final_conv_out=960, patches=16, patch_pixels=16, half_extent=0.2)
REDUCED_BODY = dict(embed_dim=12, depth=12, num_heads=2, mlp_ratio=4, deconv=(2, 960),
                    final_conv_out=1, patches=16, patch_pixels=16, half_extent=0.2)
FULL_HAND = dict(in_channels=32, out_channels=42)
REDUCED_HAND = dict(in_channels=4, out_channels=42)
FULL_DENOISER = dict(nfeats=171, seq_len=196, latent_dim=512, ff_size=1024, num_layers=8,
                     num_heads=8, cond_feature_dim=45)
REDUCED_DENOISER = dict(nfeats=171, seq_len=8, latent_dim=8, ff_size=16, num_layers=8,
                        num_heads=2, cond_feature_dim=45)
JOINTS = 15
HEATMAP = (64, 64, 64)      # (D, H, W), heatmap_shape
VOXEL_SIZE = (2, 2, 2)      # only [2] is used: metres spanned by the depth axis
SIGMA = 3.0                 # test_cfg sigma of the uncertainty blur (§3.7)
T_STEPS = 1000              # diffusion steps (§5.5)
DENOISER_STEPS = (99, 1, 0)   # the steps at which one denoising step is recorded

# ---------------------------------------------------------------------------------------------
# §1 The fisheye camera (OCamCalib polynomials; only cx, cy, C2W and W2C are used).
# ---------------------------------------------------------------------------------------------


class Camera:
    def __init__(self, path):
        with open(path) as f:
            c = json.load(f)
        self.path = path
        self.center = np.array([c["intrinsic"][0][2], c["intrinsic"][1][2]], dtype=np.float64)
        self.c2w = np.array(c["polynomialC2W"], dtype=np.float64)   # ascending powers of rho
        self.w2c = np.array(c["polynomialW2C"], dtype=np.float64)   # ascending powers of theta

    def camera2world_np(self, uv, depth):
        """§1.2, the numpy version: pixels cast to float32, then float64 with the centre."""
        depth = depth.astype(np.float32)
        p = uv.astype(np.float32) - self.center
        x, y = p[:, 0], p[:, 1]
        rho = np.sqrt(np.square(x) + np.square(y))
        zc = np.polyval(self.c2w[::-1], rho)
        ray = np.array([x, y, -zc])
        return (ray / np.linalg.norm(ray, axis=0) * depth).T

    def world2camera_np(self, points):
        """§1.3 in float64: z' = -Z, theta = atan(z'/n), rho by a running power of theta."""
        p = points.copy()
        p[:, 2] = p[:, 2] * -1
        p = p.T
        n = np.linalg.norm(p[:2], axis=0)
        if not (n != 0).all():
            raise ValueError("world2camera: a point on the optical axis")
        theta = np.arctan(p[2] / n)
        inv = 1.0 / n
        rho = self.w2c[0]
        t_i = 1.0
        for k in range(1, len(self.w2c)):
            t_i *= theta
            rho += t_i * self.w2c[k]
        return np.asarray([p[0] * inv * rho + self.center[0], p[1] * inv * rho + self.center[1]]).T

    def camera2world_torch(self, uv, depth, dtype=torch.float32):
        """§1.2, the torch version the heatmap head uses: float32 throughout, Horner from the
        highest power with each coefficient a Python scalar. `uv` (n, 2), `depth` (n,).
        dtype=float64 evaluates the same formula exactly (the fixtures' expected values)."""
        center = torch.from_numpy(self.center).to(dtype)
        p = uv.to(dtype) - center
        x, y = p[:, 0], p[:, 1]
        rho = torch.sqrt(torch.square(x) + torch.square(y))
        coeffs = self.c2w[::-1]
        acc = torch.zeros_like(rho)
        for k in range(len(coeffs) - 1):
            acc = (acc + float(coeffs[k])) * rho
        zc = acc + float(coeffs[-1])
        ray = torch.stack([x, y, -zc]).to(dtype)
        return (ray / torch.norm(ray, dim=0) * depth.to(dtype)).t()


# ---------------------------------------------------------------------------------------------
# §2.2-2.3 The patch grid, as `_create_sampling_patches` / `_generate_patch_coordinates` build it.
# ---------------------------------------------------------------------------------------------


def patch_grid(cam, n=16, m=16, half_extent=0.2, image_h=1024, image_w=1280):
    """(n*n, m, m, 2) float64: for patch k = row*n + column and sample (r, c), the normalised
    grid_sample position (g_x, g_y) = ((u - 128) - 512) / 512, (v - 512) / 512."""
    h = np.arange(n) / n + 1 / (2 * n)
    v = np.arange(n) / n + 1 / (2 * n)
    centres = np.dstack(np.meshgrid(h, v)).reshape(-1, 2)        # patch k = j*n + i: (h[i], v[j])
    ups = centres.copy()
    ups[:, 1] -= 1 / (2 * n)                                      # half a patch spacing above
    centres *= image_h
    centres[:, 0] += (image_w - image_h) / 2
    ups *= image_h
    ups[:, 0] += (image_w - image_h) / 2
    ones = np.ones(len(centres))
    c3 = cam.camera2world_np(centres, ones)
    a3 = cam.camera2world_np(ups, ones)

    s = (np.arange(m) / (m - 1) - 0.5) * 2 * half_extent            # -l .. +l inclusive
    offsets = np.dstack(np.meshgrid(s, s)).reshape(-1, 2)          # [r*m + c] = (s[c], s[r])
    out = []
    for c, a in zip(c3, a3):
        q = ((c @ c) / (a @ c)) * a                                 # up ray meets the tangent plane
        up = q - c
        right = np.cross(c, up)
        right /= np.linalg.norm(right)
        down = -up
        down /= np.linalg.norm(down)
        pts = offsets[:, 0].reshape(-1, 1) * right + offsets[:, 1].reshape(-1, 1) * down + c
        uv = cam.world2camera_np(pts).reshape(m, m, 2)
        uv[:, :, 0] -= (image_w - image_h) // 2                     # crop to the square
        out.append((uv - image_h / 2) / (image_h / 2))
    return np.asarray(out), c3


# ---------------------------------------------------------------------------------------------
# §2.4-2.5 FisheyeViT backbone, §3 the heatmap head. Attribute names = the official keys.
# ---------------------------------------------------------------------------------------------


class FisheyeToSphere(nn.Module):
    """`backbone.fisheye2sphere`: the frozen grid and the sampling (§2.4)."""

    def __init__(self, grid):
        super().__init__()
        self.patches_2d = nn.Parameter(torch.as_tensor(grid, dtype=torch.float32), requires_grad=False)

    def forward(self, img, repeat=False):
        """(B, C, 256, 256) normalised image -> (B, n*n, C, m, m). `repeat=True` is the official
        formulation (the image repeated once per patch); the default samples all patches from
        one copy, which computes every output from the same four taps (checked equal)."""
        b, ch, h, w = img.shape
        np_, mh, mw, _ = self.patches_2d.shape
        if repeat:
            x = img.unsqueeze(1).repeat_interleave(np_, dim=1).view(b * np_, ch, h, w)
            g = self.patches_2d.unsqueeze(0).repeat_interleave(b, dim=0).view(b * np_, mh, mw, 2)
            s = F.grid_sample(x, g, mode="bilinear", padding_mode="zeros", align_corners=True)
            return s.view(b, np_, ch, mh, mw).contiguous()
        g = self.patches_2d.reshape(1, np_ * mh, mw, 2).expand(b, -1, -1, -1)
        s = F.grid_sample(img, g, mode="bilinear", padding_mode="zeros", align_corners=True)
        return s.view(b, ch, np_, mh, mw).permute(0, 2, 1, 3, 4).contiguous()


class PatchEmbed(nn.Module):
    def __init__(self, pixels, dim):
        super().__init__()
        self.proj = nn.Conv2d(3, dim, kernel_size=pixels, stride=pixels, padding=0)

    def forward(self, x):
        b, n, c, h, w = x.shape
        return self.proj(x.view(b * n, c, h, w)).view(b, n, -1)


class Attention(nn.Module):
    def __init__(self, dim, heads):
        super().__init__()
        self.heads = heads
        self.scale = (dim // heads) ** -0.5
        self.qkv = nn.Linear(dim, dim * 3, bias=True)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x):
        b, n, c = x.shape
        qkv = self.qkv(x).reshape(b, n, 3, self.heads, -1).permute(2, 0, 3, 1, 4)
        q, k, v = qkv[0], qkv[1], qkv[2]
        attn = ((q * self.scale) @ k.transpose(-2, -1)).softmax(dim=-1)
        return self.proj((attn @ v).transpose(1, 2).reshape(b, n, -1))


class Mlp(nn.Module):
    def __init__(self, dim, hidden):
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x):
        return self.fc2(self.act(self.fc1(x)))


class Block(nn.Module):
    def __init__(self, dim, heads, mlp_ratio):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=1e-6)
        self.attn = Attention(dim, heads)
        self.norm2 = nn.LayerNorm(dim, eps=1e-6)
        self.mlp = Mlp(dim, int(dim * mlp_ratio))

    def forward(self, x):
        x = x + self.attn(self.norm1(x))
        return x + self.mlp(self.norm2(x))


class UndistortViT(nn.Module):
    """`backbone.*`: registration order = the official, so state_dict() lists keys in its order."""

    def __init__(self, cfg, grid):
        super().__init__()
        self.n = cfg["patches"]
        self.fisheye2sphere = FisheyeToSphere(grid)
        self.patch_embed = PatchEmbed(cfg["patch_pixels"], cfg["embed_dim"])
        self.pos_embed = nn.Parameter(torch.zeros(1, self.n * self.n + 1, cfg["embed_dim"]))
        self.blocks = nn.ModuleList(
            [Block(cfg["embed_dim"], cfg["num_heads"], cfg["mlp_ratio"]) for _ in range(cfg["depth"])])
        self.last_norm = nn.LayerNorm(cfg["embed_dim"], eps=1e-6)

    def forward(self, img, repeat=False):
        x = self.patch_embed(self.fisheye2sphere(img, repeat))
        x = x + self.pos_embed[:, 1:] + self.pos_embed[:, :1]     # the cls slot onto every token
        for blk in self.blocks:
            x = blk(x)
        x = self.last_norm(x)
        b = x.shape[0]
        return x.permute(0, 2, 1).reshape(b, -1, self.n, self.n).contiguous()   # rows = patch row j


class Heatmap3DNet(nn.Module):
    """`keypoint_head.*`: deconv.{0,3} ConvTranspose2d(k4, s2, p1, no bias), deconv.{1,4} BN,
    deconv.{2,5} ReLU; `final_conv` is built (and saved) but never applied (§3.1, §9.2)."""

    def __init__(self, cfg):
        super().__init__()
        layers, cin = [], cfg["embed_dim"]
        for cout in cfg["deconv"]:
            layers += [nn.ConvTranspose2d(cin, cout, 4, stride=2, padding=1, output_padding=0, bias=False),
                       nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]
            cin = cout
        self.deconv = nn.Sequential(*layers)
        self.final_conv = nn.Conv2d(cin, cfg["final_conv_out"], kernel_size=1)

    def forward(self, feat):
        return self.deconv(feat).view(-1, JOINTS, *HEATMAP)        # [B, J, D, H, W]


class BodyNet(nn.Module):
    def __init__(self, cfg, grid):
        super().__init__()
        self.backbone = UndistortViT(cfg, grid)
        self.keypoint_head = Heatmap3DNet(cfg)


def soft_argmax_3d(hm):
    """§3.3: one softmax per joint over all voxels; expectations of arange along W, H, D."""
    b, j, d, h, w = hm.shape
    p = F.softmax(hm.reshape(b, j, d * h * w), 2).reshape(b, j, d, h, w)
    ax = (p.sum(dim=(2, 3)) * torch.arange(w).float()[None, None, :]).sum(dim=2, keepdim=True)
    ay = (p.sum(dim=(2, 4)) * torch.arange(h).float()[None, None, :]).sum(dim=2, keepdim=True)
    az = (p.sum(dim=(3, 4)) * torch.arange(d).float()[None, None, :]).sum(dim=2, keepdim=True)
    return torch.cat((ax, ay, az), dim=2)                          # (x̂ column, ŷ row, ẑ depth)


def voxel_to_joints(cam, voxel):
    """§3.4 with the official's indexing of heatmap_shape (all 64 here):
    d = ẑ·voxel_size[2]/shape[2], u = x̂/shape[0]·1024 + 128, v = ŷ/shape[1]·1024."""
    c = voxel.clone()
    c[:, :, 2] = c[:, :, 2] * (VOXEL_SIZE[2] / HEATMAP[2])
    c[:, :, 0] = c[:, :, 0] / HEATMAP[0] * 1024 + 128
    c[:, :, 1] = c[:, :, 1] / HEATMAP[1] * 1024
    b = c.shape[0]
    joints = cam.camera2world_torch(c[:, :, :2].reshape(b * JOINTS, 2), c[:, :, 2].reshape(b * JOINTS), voxel.dtype)
    return joints.view(b, JOINTS, 3).contiguous(), c


def gaussian_weights(sigma, truncate=4.0):
    """scipy.ndimage.gaussian_filter1d's kernel: radius int(truncate·σ + 0.5), exp(-k²/2σ²),
    normalised, float64."""
    radius = int(truncate * sigma + 0.5)
    k = np.arange(-radius, radius + 1, dtype=np.float64)
    w = np.exp(-0.5 / (sigma * sigma) * k * k)
    return w / w.sum(), radius


def gaussian_filter_axes(a, sigma, axes):
    """scipy.ndimage.gaussian_filter(a, sigma, axes=axes) with its defaults (mode 'reflect' =
    half-sample symmetric, truncate 4): one 1-D pass per axis in the order given, each summed in
    float64 and stored in a's dtype (float32), as scipy's correlate1d does."""
    w, r = gaussian_weights(sigma)
    out = a
    for ax in axes:
        pad = [(0, 0)] * out.ndim
        pad[ax] = (r, r)
        p = np.pad(out.astype(np.float64), pad, mode="symmetric")
        n = out.shape[ax]
        tap = lambda k: np.take(p, np.arange(r + k, r + k + n), axis=ax)
        acc = tap(0) * w[r]
        for k in range(1, r + 1):                  # scipy's order for a symmetric kernel
            acc += (tap(k) + tap(-k)) * w[r + k]
        out = acc.astype(a.dtype)
    return out


def uncertainty_hm(logits, voxel):
    """§3.7: the blurred ReLU logits sampled trilinearly at the soft-argmax position with
    grid_sample(align_corners=False), i.e. at voxel (x̂, ŷ, ẑ) - 0.5. Returns (B, J)."""
    b, j, d, h, w = logits.shape
    blurred = gaussian_filter_axes(logits.detach().cpu().numpy(), SIGMA, axes=(2, 3, 4))
    vol = torch.from_numpy(blurred).view(b * j, 1, d, h, w)
    g = (voxel.detach().view(b * j, 1, 1, 1, 3) / HEATMAP[2] * 2 - 1)
    hm = F.grid_sample(vol, g, align_corners=False)                # mode bilinear = trilinear
    return hm.view(b, j), blurred


def run_body(net, cam, img_norm, repeat=False, with_uncertainty=True):
    feat = net.backbone(img_norm, repeat)
    logits = net.keypoint_head(feat)
    voxel = soft_argmax_3d(logits)
    joints, pix = voxel_to_joints(cam, voxel)
    out = dict(features=feat, logits=logits, voxel=voxel, uvd=pix, joints=joints)
    if with_uncertainty:
        out["hm"], out["blurred"] = uncertainty_hm(logits, voxel)
    return out


def normalise_image(rgb_u8):
    """§1.5 step 6: ToTensor (float32 / 255, CHW) then NormalizeTensor ((x - mean) / std)."""
    x = torch.from_numpy(rgb_u8.transpose(2, 0, 1).copy()).to(torch.float32).div(255)
    mean = torch.tensor([0.485, 0.456, 0.406], dtype=torch.float32)[:, None, None]
    std = torch.tensor([0.229, 0.224, 0.225], dtype=torch.float32)[:, None, None]
    return ((x - mean) / std).unsqueeze(0)


# ---------------------------------------------------------------------------------------------
# §4.1-4.2 The hand detector's keypoint head and its decoding.
# ---------------------------------------------------------------------------------------------


class TopdownHeatmapSimpleHead(nn.Module):
    """`keypoint_head.final_layer`: Conv2d(32, 42, 1) with bias, no deconvolutions, no activation."""

    def __init__(self, cin, cout):
        super().__init__()
        self.final_layer = nn.Conv2d(cin, cout, kernel_size=1, stride=1, padding=0)

    def forward(self, x):
        return self.final_layer(x)


class HandDetectorHead(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.keypoint_head = TopdownHeatmapSimpleHead(cfg["in_channels"], cfg["out_channels"])


def softargmax_2d(heatmaps):
    """§4.2 (numpy): the raw heatmap divided by its sum (no softmax), expectations of arange;
    float32 until the int64 arange makes it float64. Returns (N, K, 2) heatmap cells."""
    h, w = heatmaps.shape[2:]
    hn = heatmaps / np.sum(heatmaps, axis=(2, 3), keepdims=True)
    ax = np.sum(np.sum(hn, axis=2) * np.arange(w)[None, None, :], axis=2, keepdims=True)
    ay = np.sum(np.sum(hn, axis=3) * np.arange(h)[None, None, :], axis=2, keepdims=True)
    return np.concatenate((ax, ay), axis=2)


# ---------------------------------------------------------------------------------------------
# §5.4 The EDGE-style MotionCondDenoiser. Attribute names and registration order = the official.
# ---------------------------------------------------------------------------------------------


class RotaryEmbedding(nn.Module):
    """Rotary positions on the full latent vector: pair (2i, 2i+1) turns by pos·freqs[i],
    freqs[i] = 1 / 10000^(2i/d) (a float32 buffer, saved under every module that holds it)."""

    def __init__(self, dim, theta=10000):
        super().__init__()
        self.register_buffer("freqs", 1.0 / (theta ** (torch.arange(0, dim, 2)[: dim // 2].float() / dim)))

    def rotate_queries_or_keys(self, x):
        n = x.shape[-2]
        ang = torch.einsum("i,f->if", torch.arange(n).type(self.freqs.dtype), self.freqs)
        ang = ang.repeat_interleave(2, dim=-1)                     # (f0, f0, f1, f1, ...)
        pairs = x.reshape(*x.shape[:-1], -1, 2)
        rot = torch.stack((-pairs[..., 1], pairs[..., 0]), dim=-1).reshape(x.shape)
        return x * ang.cos() + rot * ang.sin()


class SinusoidalPosEmb(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.dim = dim

    def forward(self, t, dtype=torch.float32):
        half = self.dim // 2
        f = torch.exp(torch.arange(half).to(dtype) * -(math.log(10000) / (half - 1)))
        e = t[:, None].to(dtype) * f[None, :]
        return torch.cat((e.sin(), e.cos()), dim=-1)


class DenseFiLM(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.block = nn.Sequential(nn.Mish(), nn.Linear(dim, dim * 2))

    def forward(self, t):
        return self.block(t)[:, None, :].chunk(2, dim=-1)           # (scale, shift)


def film(x, scale_shift):
    scale, shift = scale_shift
    return (scale + 1) * x + shift


class TransformerEncoderLayer(nn.Module):
    """The condition encoder's pre-norm layer (rotary on q, k inputs; values unrotated)."""

    def __init__(self, d, heads, ff, rotary):
        super().__init__()
        self.self_attn = nn.MultiheadAttention(d, heads, dropout=0.1, batch_first=True)
        self.linear1 = nn.Linear(d, ff)
        self.dropout = nn.Dropout(0.1)
        self.linear2 = nn.Linear(ff, d)
        self.norm1 = nn.LayerNorm(d, eps=1e-5)
        self.norm2 = nn.LayerNorm(d, eps=1e-5)
        self.dropout1 = nn.Dropout(0.1)
        self.dropout2 = nn.Dropout(0.1)
        self.rotary = rotary

    def forward(self, x):
        y = self.norm1(x)
        qk = self.rotary.rotate_queries_or_keys(y)
        x = x + self.dropout1(self.self_attn(qk, qk, y, need_weights=False)[0])
        y = self.norm2(x)
        return x + self.dropout2(self.linear2(self.dropout(F.gelu(self.linear1(y)))))


class FiLMTransformerDecoderLayer(nn.Module):
    def __init__(self, d, heads, ff, rotary):
        super().__init__()
        self.self_attn = nn.MultiheadAttention(d, heads, dropout=0.1, batch_first=True)
        self.multihead_attn = nn.MultiheadAttention(d, heads, dropout=0.1, batch_first=True)
        self.linear1 = nn.Linear(d, ff)
        self.dropout = nn.Dropout(0.1)
        self.linear2 = nn.Linear(ff, d)
        self.norm1 = nn.LayerNorm(d, eps=1e-5)
        self.norm2 = nn.LayerNorm(d, eps=1e-5)
        self.norm3 = nn.LayerNorm(d, eps=1e-5)
        self.dropout1 = nn.Dropout(0.1)
        self.dropout2 = nn.Dropout(0.1)
        self.dropout3 = nn.Dropout(0.1)
        self.film1 = DenseFiLM(d)
        self.film2 = DenseFiLM(d)
        self.film3 = DenseFiLM(d)
        self.rotary = rotary

    def forward(self, x, mem, t):
        y = self.norm1(x)
        qk = self.rotary.rotate_queries_or_keys(y)
        x = x + film(self.dropout1(self.self_attn(qk, qk, y, need_weights=False)[0]), self.film1(t))
        y = self.norm2(x)
        q = self.rotary.rotate_queries_or_keys(y)
        k = self.rotary.rotate_queries_or_keys(mem)
        x = x + film(self.dropout2(self.multihead_attn(q, k, mem, need_weights=False)[0]), self.film2(t))
        y = self.norm3(x)
        ffo = self.dropout3(self.linear2(self.dropout(F.gelu(self.linear1(y)))))
        return x + film(ffo, self.film3(t))


class DecoderLayerStack(nn.Module):
    def __init__(self, stack):
        super().__init__()
        self.stack = stack


class MotionCondDenoiser(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        d, ff, heads = cfg["latent_dim"], cfg["ff_size"], cfg["num_heads"]
        self.rotary = RotaryEmbedding(d)
        self.abs_pos_encoding = nn.Identity()
        self.time_mlp = nn.Sequential(SinusoidalPosEmb(d), nn.Linear(d, d * 4), nn.Mish())
        self.to_time_cond = nn.Sequential(nn.Linear(d * 4, d))
        self.to_time_tokens = nn.Sequential(nn.Linear(d * 4, d * 2))   # then "b (r d) -> b r d", r = 2
        self.null_cond_embed = nn.Parameter(torch.zeros(1, cfg["seq_len"], d))
        self.null_cond_hidden = nn.Parameter(torch.zeros(1, d))
        self.norm_cond = nn.LayerNorm(d)
        self.input_projection = nn.Linear(cfg["nfeats"], d)
        self.cond_encoder = nn.Sequential(*[TransformerEncoderLayer(d, heads, ff, self.rotary) for _ in range(2)])
        self.cond_projection = nn.Linear(cfg["cond_feature_dim"], d)
        self.non_attn_cond_projection = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.seqTransDecoder = DecoderLayerStack(
            nn.ModuleList([FiLMTransformerDecoderLayer(d, heads, ff, self.rotary) for _ in range(cfg["num_layers"])]))
        self.final_layer = nn.Linear(d, cfg["nfeats"])

    def forward(self, x, cond, times, drop_condition):
        """One pass; `drop_condition` = the official cond_drop_prob of 1 (True) or 0 (False)."""
        b = x.shape[0]
        x = self.abs_pos_encoding(self.input_projection(x))
        cond_tokens = self.cond_encoder(self.abs_pos_encoding(self.cond_projection(cond)))
        keep = torch.full((b,), not drop_condition, dtype=torch.bool)
        cond_tokens = torch.where(keep[:, None, None], cond_tokens, self.null_cond_embed.to(cond_tokens.dtype))
        cond_hidden = self.non_attn_cond_projection(cond_tokens.mean(dim=-2))
        emb = self.time_mlp[0](times, self.input_projection.weight.dtype)
        t_hidden = self.time_mlp[2](self.time_mlp[1](emb))
        t = self.to_time_cond(t_hidden)
        t_tokens = self.to_time_tokens(t_hidden).reshape(b, 2, -1)
        t = t + torch.where(keep[:, None], cond_hidden, self.null_cond_hidden.to(t.dtype))
        mem = self.norm_cond(torch.cat((cond_tokens, t_tokens), dim=-2))
        for layer in self.seqTransDecoder.stack:
            x = layer(x, mem, t)
        return self.final_layer(x)

    def guided_forward(self, x, cond, times, weight):
        unc = self.forward(x, cond, times, drop_condition=True)
        conditioned = self.forward(x, cond, times, drop_condition=False)
        return unc + (conditioned - unc) * weight


def cosine_schedule_buffers(n=T_STEPS, s=8e-3):
    """§5.5: make_beta_schedule('cosine') in float64, then float32 buffers, cumprod in float32."""
    ts = torch.arange(n + 1, dtype=torch.float64) / n + s
    ab = torch.cos(ts / (1 + s) * np.pi / 2).pow(2)
    ab = ab / ab[0]
    betas = torch.Tensor(np.clip((1 - ab[1:] / ab[:-1]).numpy(), a_min=0, a_max=0.999))
    alphas = 1.0 - betas
    acp = torch.cumprod(alphas, dim=0)
    acp_prev = torch.cat([torch.ones(1), acp[:-1]])
    pv = betas * (1.0 - acp_prev) / (1.0 - acp)
    buf = collections.OrderedDict()
    buf["betas"] = betas
    buf["alphas_cumprod"] = acp
    buf["alphas_cumprod_prev"] = acp_prev
    buf["sqrt_alphas_cumprod"] = torch.sqrt(acp)
    buf["sqrt_one_minus_alphas_cumprod"] = torch.sqrt(1.0 - acp)
    buf["log_one_minus_alphas_cumprod"] = torch.log(1.0 - acp)
    buf["sqrt_recip_alphas_cumprod"] = torch.sqrt(1.0 / acp)
    buf["sqrt_recipm1_alphas_cumprod"] = torch.sqrt(1.0 / acp - 1)
    buf["posterior_variance"] = pv
    buf["posterior_log_variance_clipped"] = torch.log(torch.clamp(pv, min=1e-20))
    buf["posterior_mean_coef1"] = betas * torch.sqrt(acp_prev) / (1.0 - acp)
    buf["posterior_mean_coef2"] = (1.0 - acp_prev) * torch.sqrt(alphas) / (1.0 - acp)
    buf["p2_loss_weight"] = (1 + acp / (1 - acp)) ** -0.0
    return buf


def denoise_step(model, buf, x_t, obs, conf, t, noise, guidance_weight=0.0, k=0.1):
    """§5.6, one iteration of p_sample_loop with the RefinerJointPosition of §5.3:
    x̂₀ = guided_forward (guidance clipped to min(w, 1) below t = 100), blended towards the
    observation with w = sigmoid(k(t - T(1 - c))), the posterior mean, plus σ_t·noise if t > 0."""
    b = x_t.shape[0]
    times = torch.full((b,), t, dtype=torch.long)
    if t > 1.0 * T_STEPS:
        gw = min(guidance_weight, 0)
    elif t < 0.1 * T_STEPS:
        gw = min(guidance_weight, 1)
    else:
        gw = guidance_weight
    x0 = model.guided_forward(x_t, obs[..., :45], times, gw)
    w = 1 / (1 + torch.exp(-k * (t - T_STEPS * (1 - conf))))
    x0b = x0 + (obs - x0) * w
    mean = buf["posterior_mean_coef1"][t] * x0b + buf["posterior_mean_coef2"][t] * x_t
    nonzero = 0.0 if t == 0 else 1.0
    x_next = mean + nonzero * (0.5 * buf["posterior_log_variance_clipped"][t]).exp() * noise
    return dict(x0=x0, weight=w, x0_blended=x0b, mean=mean, x_next=x_next)


# ---------------------------------------------------------------------------------------------
# Random weights. Scales keep every activation of order one, so that the fixtures exercise
# the numbers (softmaxes neither flat nor one-hot); BN running statistics are random too.
# ---------------------------------------------------------------------------------------------


def randomise(module, gen, scale_overrides=None):
    scale_overrides = scale_overrides or {}
    with torch.no_grad():
        for name, p in module.named_parameters():
            if name.endswith("patches_2d"):
                continue
            if name in scale_overrides:
                mean, std = scale_overrides[name]
                p.copy_(mean + std * torch.randn(p.shape, generator=gen))
                continue
            leaf = name.rsplit(".", 1)[-1]
            if p.dim() == 1 and ("norm" in name or is_norm(module, name)) and leaf == "weight":
                p.copy_(1.0 + 0.2 * torch.randn(p.shape, generator=gen))
            elif p.dim() == 1:
                p.copy_(0.1 * torch.randn(p.shape, generator=gen))
            else:
                fan_in = p[0].numel() if not isinstance(owner(module, name), nn.ConvTranspose2d) \
                    else p.shape[0] * p.shape[2] * p.shape[3] // 4
                p.copy_(torch.randn(p.shape, generator=gen) / math.sqrt(max(fan_in, 1)))
        for name, bufr in module.named_buffers():
            if name.endswith("running_mean"):
                bufr.copy_(0.3 * torch.randn(bufr.shape, generator=gen))
            elif name.endswith("running_var"):
                bufr.copy_(0.5 + torch.rand(bufr.shape, generator=gen))
            elif name.endswith("num_batches_tracked"):
                bufr.fill_(1000)


def owner(module, name):
    m = module
    for part in name.split(".")[:-1]:
        m = getattr(m, part)
    return m


def is_norm(module, name):
    return isinstance(owner(module, name), (nn.LayerNorm, nn.BatchNorm2d))


def mmcv_checkpoint(state_dict, meta):
    return {"meta": meta, "state_dict": state_dict}


# ---------------------------------------------------------------------------------------------
# Self-checks against reference-method.md's numbers (values computed there independently of
# this script) and between equivalent formulations.
# ---------------------------------------------------------------------------------------------


def check(cond, what, report):
    report.append(("ok  " if cond else "FAIL") + " " + what)
    if not cond:
        print("FAIL", what, file=sys.stderr)


def check_camera_and_grid(cam, report):
    p = cam.camera2world_np(np.array([[640.0, 512.0], [300.0, 800.0]]), np.array([1.0, 0.5]))
    ref = np.array([[0.086668, -0.052960, 0.994829], [-0.376936, 0.326448, 0.036751]])
    check(np.abs(p - ref).max() < 1e-6, f"§1.2 camera2world reference values (max err {np.abs(p - ref).max():.1e})", report)
    q = cam.world2camera_np(np.array([[0.2, 0.3, 1.0], [-0.2, 0.17, 0.53]]))
    ref = np.array([[670.836977, 611.731155], [512.012258, 614.737124]])
    check(np.abs(q - ref).max() < 1e-5, f"§1.3 world2camera reference values (max err {np.abs(q - ref).max():.1e})", report)
    pt = cam.camera2world_torch(torch.tensor([[640.0, 512.0]]), torch.tensor([1.0])).numpy()
    check(np.abs(pt - p[:1]).max() < 1e-6, "§1.2 torch float32 camera2world agrees with the numpy one", report)

    grid, centres = patch_grid(cam, half_extent=0.2)
    refs = {0: [(-1.448080, -0.468209), (-0.275517, -1.331534), (-1.124310, -0.513865), (-0.640420, -0.985518)],
            136: [(-0.048975, -0.048730), (0.173271, -0.051091), (-0.051358, 0.172246), (0.172583, 0.176292)],
            255: [(0.657402, 0.986725), (1.113162, 0.437776), (0.229194, 1.388754), (1.456492, 0.403405)]}
    err = 0.0
    for n, corners in refs.items():
        got = [grid[n, 0, 0], grid[n, 0, 15], grid[n, 15, 0], grid[n, 15, 15]]
        err = max(err, max(np.abs(np.array(g) - np.array(r)).max() for g, r in zip(got, corners)))
    check(err < 2e-6, f"§2.3 grid corners of patches 0, 136, 255 at l = 0.2 (max err {err:.1e})", report)
    g1, _ = patch_grid(cam, half_extent=0.1)
    r1 = np.array([(0.005882, 0.005551), (0.119330, 0.005149), (0.004906, 0.118842), (0.118796, 0.120151)])
    got = np.array([g1[136, 0, 0], g1[136, 0, 15], g1[136, 15, 0], g1[136, 15, 15]])
    check(np.abs(got - r1).max() < 2e-6, f"§2.3 grid corners of patch 136 at l = 0.1 (max err {np.abs(got - r1).max():.1e})", report)
    rc = np.array([[-0.336243, -0.366424, -0.867568], [0.194910, 0.056167, 0.979212]])
    check(np.abs(centres[[0, 136]] - rc).max() < 2e-6, "§2.3 centre rays of patches 0 and 136", report)
    outside = float((np.abs(grid) > 1).any(axis=-1).mean())
    outside_any = float((np.abs(grid) > 1).mean())
    report.append(f"info grid values outside [-1, 1]: {100 * outside_any:.2f} % of coordinates "
                  f"({100 * outside:.2f} % of points); §2.3 says 3.3 % for l = 0.2")
    return grid


def check_schedule(buf, report):
    rows = {0: (4.1284e-5, 0.999959, 0.999472, 0.0, 0.0), 1: (4.6142e-5, 0.999913, 0.527685, 0.472382, 0.004669),
            99: (5.2690e-4, 0.972093, 0.018620, 0.981378, 0.022743)}
    worst = 0.0
    for t, (beta, ab, c1, c2, sig) in rows.items():
        got = (buf["betas"][t].item(), buf["alphas_cumprod"][t].item(), buf["posterior_mean_coef1"][t].item(),
               buf["posterior_mean_coef2"][t].item(), math.sqrt(buf["posterior_variance"][t].item()))
        for g, r in zip(got, (beta, ab, c1, c2, sig)):
            worst = max(worst, abs(g - r) / max(abs(r), 1e-4))
    check(worst < 1e-3, f"§5.5 schedule table (t = 0, 1, 99) to the table's digits (worst rel {worst:.1e})", report)


# ---------------------------------------------------------------------------------------------
# Building the fixtures
# ---------------------------------------------------------------------------------------------


def find_calibration(path):
    for p in ([path] if path else []) + CALIBRATION_CANDIDATES:
        if p and os.path.exists(p):
            return os.path.abspath(p)
    sys.exit("fisheye.calibration_01_12.json not found: pass --calibration PATH")


def body_input_image(seed):
    """A 256² uint8 RGB input: noise over smooth colour gradients, black outside the disc mask of
    §1.5 mapped to the 256² input (u = 4x + 1.5 + 128, v = 4y + 1.5, radius 509 about (640, 512))."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:256, 0:256].astype(np.float64)
    base = np.stack([128 + 80 * np.sin(x / 23.0), 128 + 80 * np.cos(y / 17.0), 128 + 60 * np.sin((x + y) / 31.0)], -1)
    img = np.clip(base + rng.normal(0, 40, base.shape), 0, 255).round().astype(np.uint8)
    u, v = 4 * x + 1.5 + 128, 4 * y + 1.5
    img[(u - 640) ** 2 + (v - 512) ** 2 > 509 ** 2] = 0
    return img


def max_abs(a, b):
    return float((torch.as_tensor(a).double() - torch.as_tensor(b).double()).abs().max())


def build(cal_path):
    """Everything is computed twice: in float64 from the float32 weights and inputs (the exact
    value of the official formulas: the expected outputs) and in float32 as torch runs it on
    this CPU (its distance from the float64 values is recorded as the float32 noise floor)."""
    torch.manual_seed(0)
    report, floor = [], collections.OrderedDict()
    cam = Camera(cal_path)
    grid = check_camera_and_grid(cam, report)
    files = collections.OrderedDict()     # name -> object (np array or checkpoint dict)

    # ---- body network ----
    gen = torch.Generator().manual_seed(50)
    body = BodyNet(REDUCED_BODY, grid).eval()
    randomise(body, gen, {
        "backbone.pos_embed": (0.0, 0.5),
        # BN affine of the two deconv stages: logits of a few units, so the softmax over 64³
        # voxels is neither flat nor one voxel.
        "keypoint_head.deconv.1.weight": (1.0, 0.2), "keypoint_head.deconv.1.bias": (0.0, 0.2),
        "keypoint_head.deconv.4.weight": (1.5, 0.3), "keypoint_head.deconv.4.bias": (0.0, 0.5),
    })
    body64 = copy.deepcopy(body).double()
    img = body_input_image(51)
    x = normalise_image(img)
    with torch.no_grad():
        out = run_body(body64, cam, x.double())
        o32 = run_body(body, cam, x)
        o32_rep = run_body(body, cam, x, repeat=True, with_uncertainty=False)
        tokens_rep = body.backbone.fisheye2sphere(x, repeat=True)
        tokens = body.backbone.fisheye2sphere(x)
    check(torch.equal(tokens, tokens_rep), "one-copy grid_sample equals the official repeated-image form, bit for bit", report)
    check(torch.equal(o32["logits"], o32_rep["logits"]), "body logits identical with the repeated-image sampling", report)
    # The grid_sample convention, checked by hand: align_corners=True puts g = -1 and +1 on the
    # centres of the first and last pixel, so g -> pixel index (g + 1)/2·255.
    check_manual_sampling(x, grid, tokens, report)
    check_manual_uncertainty(out, report)
    for k in ("features", "logits", "voxel", "joints", "hm"):
        floor["body_" + k] = max_abs(o32[k], out[k]) * (1000 if k == "joints" else 1)
    with torch.no_grad():
        v_exact = soft_argmax_3d(o32["logits"].double())
    floor["body_voxel_from_f32_logits_by_f32_soft_argmax"] = max_abs(o32["voxel"], v_exact)

    sd = body.state_dict()
    meta = dict(note="egomocap parity fixture: random weights, reduced widths, official key names (scripts/official-fixtures.py)",
                config=json.dumps(dict(body=REDUCED_BODY, heatmap_shape=HEATMAP, voxel_size=VOXEL_SIZE, sigma=SIGMA)),
                epoch=0, iter=0)
    files["fisheyevit.pth"] = mmcv_checkpoint(sd, meta)
    files["body_input_rgb.npy"] = img
    files["body_tokens_sample.npy"] = body64.backbone.fisheye2sphere(x.double())[:, ::37].float().numpy()
    files["body_features.npy"] = out["features"].float().numpy()
    lg = out["logits"]
    files["body_logits_sample.npy"] = lg[:, :, 1::8, 3::8, 6::8].float().numpy()
    files["body_logits_stats.npy"] = np.stack([lg.sum(dim=(2, 3, 4)).numpy(), lg.amax(dim=(2, 3, 4)).numpy(),
                                               (lg > 0).double().mean(dim=(2, 3, 4)).numpy()], axis=-1)
    files["body_voxel.npy"] = out["voxel"].numpy()
    files["body_uvd.npy"] = out["uvd"].numpy()
    files["body_joints.npy"] = out["joints"].numpy()
    files["body_hm.npy"] = out["hm"].numpy()
    v = out["voxel"][0]
    report.append(f"info body: voxel x̂ {v[:, 0].min():.2f}..{v[:, 0].max():.2f}, ŷ {v[:, 1].min():.2f}..{v[:, 1].max():.2f}, "
                  f"ẑ {v[:, 2].min():.2f}..{v[:, 2].max():.2f}; logits 0..{lg.max():.2f}, "
                  f"{100 * (lg > 0).double().mean():.0f} % > 0; HM {out['hm'].min():.3f}..{out['hm'].max():.3f}")

    # ---- hand detector head ----
    gen = torch.Generator().manual_seed(52)
    hand = HandDetectorHead(REDUCED_HAND).eval()
    # Mostly positive weights on blob-shaped features: every heatmap's sum is far from 0, so
    # the sum-normalised soft-argmax (§4.2) is well conditioned, and the features' noise still
    # leaves negative values in every heatmap.
    randomise(hand, gen, {"keypoint_head.final_layer.weight": (0.5, 0.3),
                          "keypoint_head.final_layer.bias": (0.0, 0.05)})
    feat = hand_features(REDUCED_HAND["in_channels"], 53)
    with torch.no_grad():
        heat = copy.deepcopy(hand).double().keypoint_head(torch.from_numpy(feat).double()).numpy()
        heat32 = hand.keypoint_head(torch.from_numpy(feat)).numpy()
    kp, cells = hand_keypoints(heat)
    kp32, _ = hand_keypoints(heat32)
    floor["hand_keypoints_px"] = float(np.abs(kp32 - kp).max())
    check(bool((heat < 0).any()), "hand heatmaps contain negative values (§9.12's sum normalisation exercised)", report)
    report.append(f"info hand: keypoints u {kp[..., 0].min():.1f}..{kp[..., 0].max():.1f}, v {kp[..., 1].min():.1f}..{kp[..., 1].max():.1f} px")
    files["hand_detection.pth"] = mmcv_checkpoint(hand.state_dict(), dict(
        note=meta["note"] + "; HRNet-W32 backbone not included", config=json.dumps(REDUCED_HAND), epoch=0, iter=0))
    files["hand_features.npy"] = feat
    files["hand_heatmap_sample.npy"] = heat[:, :, 2::8, 5::8].astype(np.float32)
    files["hand_heatmap_sums.npy"] = heat.sum(axis=(2, 3))
    files["hand_cells.npy"] = cells
    files["hand_keypoints.npy"] = kp

    # ---- denoiser ----
    gen = torch.Generator().manual_seed(54)
    den = MotionCondDenoiser(REDUCED_DENOISER).eval()
    randomise(den, gen, {"null_cond_embed": (0.0, 1.0), "null_cond_hidden": (0.0, 1.0)})
    master = MotionCondDenoiser(REDUCED_DENOISER).eval()               # the never-updated EMA copy
    randomise(master, torch.Generator().manual_seed(55))
    buf = cosine_schedule_buffers()
    check_schedule(buf, report)
    check_denoiser_pieces(den, report)
    sd = collections.OrderedDict()
    # The order state_dict() gives the demo's RefineEdgeDiffusionHandsUncertainty: its `model`,
    # then `diffusion_model`'s own buffers, then that module's children `model` (the same
    # object as the first) and `master_model` (a deep copy made at construction, never updated).
    for k, t in den.state_dict().items():
        sd["model." + k] = t
    for k, t in buf.items():
        sd["diffusion_model." + k] = t
    for k, t in den.state_dict().items():
        sd["diffusion_model.model." + k] = t                          # the same tensors (one module)
    for k, t in master.state_dict().items():
        sd["diffusion_model.master_model." + k] = t
    files["diffusion_denoiser.pth"] = mmcv_checkpoint(sd, dict(
        note=meta["note"], config=json.dumps(REDUCED_DENOISER), epoch=0, iter=0))

    L, Fd = REDUCED_DENOISER["seq_len"], REDUCED_DENOISER["nfeats"]
    g = torch.Generator().manual_seed(56)
    obs = torch.randn((1, L, Fd), generator=g)
    x_t = torch.randn((1, L, Fd), generator=g)
    noise = torch.randn((len(DENOISER_STEPS), 1, L, Fd), generator=g)
    # §5.3: body c = 0.995 + 0.005·HM/max(HM) per joint, repeated over x, y, z; hands c = 1.
    hm = 0.2 + torch.rand((1, L, JOINTS), generator=g)
    c_body = (0.995 + 0.005 * hm / hm.max()).repeat_interleave(3, dim=-1)
    conf = torch.cat([c_body, torch.ones((1, L, Fd - 45))], dim=-1)
    den64 = copy.deepcopy(den).double()
    buf64 = {k: t.double() for k, t in buf.items()}
    steps = collections.defaultdict(list)
    worst = collections.defaultdict(float)
    with torch.no_grad():
        for i, t in enumerate(DENOISER_STEPS):
            r = denoise_step(den64, buf64, x_t.double(), obs.double(), conf.double(), t, noise[i].double())
            r32 = denoise_step(den, buf, x_t, obs, conf, t, noise[i])
            unc = den(x_t, obs[..., :45], torch.full((1,), t, dtype=torch.long), drop_condition=True)
            check(torch.equal(r32["x0"], unc), f"t = {t}: guided_forward with weight 0 is the unconditional pass exactly", report)
            for k in r:
                steps[k].append(r[k])
                worst[k] = max(worst[k], max_abs(r32[k], r[k]))
    for k, w in worst.items():
        floor["denoiser_" + k] = w
    files["denoiser_x_t.npy"] = x_t.numpy()
    files["denoiser_obs.npy"] = obs.numpy()
    files["denoiser_conf.npy"] = conf.numpy()
    files["denoiser_noise.npy"] = noise.numpy()
    files["denoiser_steps.npy"] = np.array(DENOISER_STEPS, dtype=np.int64)
    for k in ("x0", "weight", "x0_blended", "mean", "x_next"):
        files[f"denoiser_{k}.npy"] = torch.stack(steps[k]).float().numpy()
    for k, w in floor.items():
        report.append(f"info float32 floor {k}: max |torch float32 on this CPU - float64| = {w:.2e}"
                      + (" mm" if k == "body_joints" else " px" if k.endswith("_px") else ""))
    return files, report, floor


def hand_keypoints(heat):
    cells = softargmax_2d(heat)
    kp = np.empty_like(cells)
    kp[..., 0] = cells[..., 0] * 16 + 128
    kp[..., 1] = cells[..., 1] * 16
    return kp, cells


def hand_features(c, seed):
    """(1, c, 64, 64) float32 stand-in for the HRNet output: Gaussian blobs at random places plus
    noise, so that the 42 keypoints land away from the map's centre and from each other."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:64, 0:64].astype(np.float64)
    f = np.empty((1, c, 64, 64))
    for k in range(c):
        cx, cy, s = rng.uniform(8, 56), rng.uniform(8, 56), rng.uniform(4, 10)
        f[0, k] = 2 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * s * s)) + 0.2 * rng.normal(size=(64, 64))
    return f.astype(np.float32)


def check_manual_sampling(x, grid, tokens, report):
    """Bilinear sampling of patch 136 written out: index = (g + 1)/2·255, zero outside."""
    img = x[0].double().numpy()
    g = grid[136]
    fx = (g[..., 0] + 1) / 2 * 255
    fy = (g[..., 1] + 1) / 2 * 255
    x0, y0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    out = np.zeros((3, 16, 16))
    for dy in (0, 1):
        for dx in (0, 1):
            xi, yi = x0 + dx, y0 + dy
            wgt = (1 - np.abs(fx - xi)) * (1 - np.abs(fy - yi))
            ok = (xi >= 0) & (xi < 256) & (yi >= 0) & (yi < 256)
            out += np.where(ok, wgt, 0) * img[:, np.clip(yi, 0, 255), np.clip(xi, 0, 255)]
    err = np.abs(out - tokens[0, 136].double().numpy()).max()
    check(err < 1e-4, f"patch 136 sampled by hand at (g + 1)/2·255 matches grid_sample(align_corners=True) (max err {err:.1e})", report)


def check_manual_uncertainty(out, report):
    """HM of joint 0 by hand: trilinear interpolation of the blurred volume at voxel - 0.5."""
    vol = out["blurred"][0, 0].astype(np.float64)
    px, py, pz = (out["voxel"][0, 0].double().numpy() - 0.5)
    i0, j0, k0 = int(np.floor(px)), int(np.floor(py)), int(np.floor(pz))
    acc = 0.0
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                w = (1 - abs(px - i0 - dx)) * (1 - abs(py - j0 - dy)) * (1 - abs(pz - k0 - dz))
                acc += w * vol[k0 + dz, j0 + dy, i0 + dx]
    got = out["hm"][0, 0].item()
    check(abs(acc - got) < 1e-4 * max(1, abs(acc)), f"HM of joint 0 by hand at voxel - 0.5 matches grid_sample(align_corners=False) ({acc:.6f} vs {got:.6f})", report)
    w, r = gaussian_weights(SIGMA)
    check(r == 12 and len(w) == 25 and abs(w.sum() - 1) < 1e-15, "Gaussian σ = 3: radius 12, 25 taps, sum 1", report)


def check_denoiser_pieces(den, report):
    """The rotary as complex multiplication and nn.MultiheadAttention as its formula."""
    g = torch.Generator().manual_seed(7)
    d = REDUCED_DENOISER["latent_dim"]
    x = torch.randn((2, 5, d), generator=g)
    y = den.rotary.rotate_queries_or_keys(x)
    z = torch.view_as_complex(x.reshape(2, 5, d // 2, 2).double().contiguous())
    pos = torch.arange(5, dtype=torch.float64)[:, None] * den.rotary.freqs.double()[None, :]
    ref = torch.view_as_real(z * torch.exp(1j * pos)).reshape(2, 5, d)
    check((y.double() - ref).abs().max().item() < 1e-5, "rotary: pair (2i, 2i+1) turned by pos·10000^(-2i/d)", report)
    mha = den.seqTransDecoder.stack[0].multihead_attn
    q, k, v = torch.randn((1, 5, d), generator=g), torch.randn((1, 7, d), generator=g), torch.randn((1, 7, d), generator=g)
    with torch.no_grad():
        got = mha(q, k, v, need_weights=False)[0]
        W, bb = mha.in_proj_weight, mha.in_proj_bias
        h = REDUCED_DENOISER["num_heads"]
        qq = (q @ W[:d].T + bb[:d]).view(1, 5, h, -1).transpose(1, 2)
        kk = (k @ W[d:2 * d].T + bb[d:2 * d]).view(1, 7, h, -1).transpose(1, 2)
        vv = (v @ W[2 * d:].T + bb[2 * d:]).view(1, 7, h, -1).transpose(1, 2)
        a = torch.softmax(qq @ kk.transpose(-1, -2) / math.sqrt(d // h), dim=-1) @ vv
        ref = a.transpose(1, 2).reshape(1, 5, d) @ mha.out_proj.weight.T + mha.out_proj.bias
    check((got - ref).abs().max().item() < 1e-5, "MultiheadAttention = in_proj rows [q; k; v], softmax(qkᵀ/√dh)v, out_proj", report)


# ---------------------------------------------------------------------------------------------
# Writing, manifest, checking
# ---------------------------------------------------------------------------------------------


def describe_checkpoint(ck):
    """The state dict's keys in file order; the denoiser's three copies listed once, by prefix."""
    sd = ck["state_dict"]
    d = collections.OrderedDict(top_level=list(ck.keys()), meta=ck["meta"], keys=len(sd))
    prefixes = ["model.", "diffusion_model.model.", "diffusion_model.master_model."]
    if all(any(k.startswith(p) for k in sd) for p in prefixes):
        inner = [k[len("model."):] for k in sd if k.startswith("model.")]
        for p in prefixes:
            assert [k[len(p):] for k in sd if k.startswith(p)] == inner, p
        d["state_dict_note"] = ("model.<key> for each <key> of denoiser_keys in this order, then the "
                                "schedule_buffers, then diffusion_model.model.<key> (the same tensors as "
                                "model.<key>), then diffusion_model.master_model.<key> (other values)")
        d["denoiser_keys"] = describe_state_dict(collections.OrderedDict((k, sd["model." + k]) for k in inner))
        d["schedule_buffers"] = describe_state_dict(collections.OrderedDict(
            (k, v) for k, v in sd.items() if not any(k.startswith(p) for p in prefixes)))
    else:
        d["state_dict"] = describe_state_dict(sd)
    return d


def describe_state_dict(sd):
    """[[key, shape, dtype], ...] in the state dict's order."""
    return [[k, list(v.shape), str(v.dtype).replace("torch.", "")] for k, v in sd.items()]


def full_size_shapes():
    """Key lists at the official sizes, from the same classes (no weights are written)."""
    with torch.device("meta"):
        body = BodyNet(FULL_BODY, np.zeros((256, 16, 16, 2)))
        hand = HandDetectorHead(FULL_HAND)
        den = MotionCondDenoiser(FULL_DENOISER)
    shapes = {k: list(v.shape) for k, v in body.state_dict().items()}
    issue_50 = {"backbone.patch_embed.proj.weight": [768, 3, 16, 16], "backbone.pos_embed": [1, 257, 768],
                "backbone.fisheye2sphere.patches_2d": [256, 16, 16, 2], "backbone.blocks.11.attn.qkv.weight": [2304, 768],
                "backbone.blocks.11.mlp.fc1.weight": [3072, 768], "backbone.last_norm.weight": [768],
                "keypoint_head.deconv.0.weight": [768, 1024, 4, 4], "keypoint_head.deconv.1.running_var": [1024],
                "keypoint_head.deconv.3.weight": [1024, 960, 4, 4], "keypoint_head.deconv.4.weight": [960],
                "keypoint_head.final_conv.weight": [960, 960, 1, 1]}
    for k, v in issue_50.items():
        assert shapes.get(k) == v, (k, shapes.get(k), v)
    assert [list(v.shape) for v in hand.state_dict().values()] == [[42, 32, 1, 1], [42]]
    return dict(body=describe_state_dict(body.state_dict()), hand_head=describe_state_dict(hand.state_dict()),
                denoiser_model=describe_state_dict(den.state_dict()),
                denoiser_parameters=sum(p.numel() for p in den.parameters()),
                body_parameters=sum(p.numel() for n, p in body.named_parameters() if "patches_2d" not in n))


def write(files, report, floor, cal_path, out_dir):
    os.makedirs(out_dir, exist_ok=True)
    manifest = collections.OrderedDict()
    manifest["generator"] = "scripts/official-fixtures.py"
    manifest["torch"] = torch.__version__
    manifest["numpy"] = np.__version__
    manifest["calibration"] = os.path.basename(cal_path)
    manifest["reduced_config"] = dict(body=REDUCED_BODY, hand=REDUCED_HAND, denoiser=REDUCED_DENOISER,
                                      heatmap_shape=HEATMAP, voxel_size=VOXEL_SIZE, sigma=SIGMA,
                                      diffusion_steps=T_STEPS, denoiser_steps_recorded=list(DENOISER_STEPS),
                                      guidance_weight=0.0, refiner_k=0.1)
    manifest["full_config"] = dict(body=FULL_BODY, hand=FULL_HAND, denoiser=FULL_DENOISER)
    manifest["key_format"] = "state-dict entries are [key, shape, dtype], in the file's order"
    manifest["checkpoints"] = {}
    manifest["arrays"] = {}
    for name, obj in files.items():
        path = os.path.join(out_dir, name)
        if name.endswith(".pth"):
            torch.save(obj, path)
            manifest["checkpoints"][name] = describe_checkpoint(obj)
        else:
            np.save(path, obj)
            manifest["arrays"][name] = dict(shape=list(obj.shape), dtype=str(obj.dtype),
                                            sha256=hashlib.sha256(np.ascontiguousarray(obj).tobytes()).hexdigest())
    manifest["array_meaning"] = ARRAY_MEANING
    manifest["full_size_keys"] = full_size_shapes()
    manifest["float32_floor"] = floor
    manifest["self_checks"] = report
    with open(os.path.join(out_dir, "manifest.json"), "w") as f:
        f.write(compact_json(manifest) + "\n")


def compact_json(obj, indent=0):
    """JSON with one line per leaf record (a key's {key, shape, dtype}, an array's entry)."""
    pad = " " * (indent + 1)
    scalar_list = lambda o: isinstance(o, list) and all(not isinstance(e, (dict, list)) for e in o)
    flat = lambda o: not isinstance(o, (dict, list)) or scalar_list(o) or (
        isinstance(o, list) and all(not isinstance(e, dict) and (not isinstance(e, list) or scalar_list(e))
                                    for e in o) and len(o) <= 4) or (
        isinstance(o, dict) and all(flat(e) and not isinstance(e, dict) for e in o.values()))
    if flat(obj):
        return json.dumps(obj, ensure_ascii=False)
    if isinstance(obj, dict):
        body = (",\n").join(f"{pad}{json.dumps(k)}: {compact_json(v, indent + 1)}" for k, v in obj.items())
        return "{\n" + body + "\n" + " " * indent + "}"
    body = (",\n").join(pad + compact_json(v, indent + 1) for v in obj)
    return "[\n" + body + "\n" + " " * indent + "]"


ARRAY_MEANING = {
    "body_input_rgb.npy": "(256, 256, 3) uint8 RGB network input before ToTensor/NormalizeTensor (§1.5 step 6): x = (u8/255 - mean)/std, float32",
    "body_tokens_sample.npy": "(1, 7, 3, 16, 16) float32: patches 0, 37, 74, ..., 222 of fisheye2sphere's output (B, 256, 3, 16, 16)",
    "body_features.npy": "(1, C, 16, 16) float32: last_norm output permuted to (B, C, patch row j, patch column i)",
    "body_logits_sample.npy": "(1, 15, 8, 8, 8) float32: logits[:, :, 1::8, 3::8, 6::8] of the (B, 15, D, H, W) = (1, 15, 64, 64, 64) ReLU heatmap",
    "body_logits_stats.npy": "(1, 15, 3) float64 per joint over all 64³ voxels: [sum (float64 of the float32 logits), max, fraction > 0]",
    "body_voxel.npy": "(1, 15, 3) float32 soft-argmax (x̂ column, ŷ row, ẑ depth) in voxels",
    "body_uvd.npy": "(1, 15, 3) float32 (u, v) original 1280×1024 pixels and depth d in metres (§3.4)",
    "body_joints.npy": "(1, 15, 3) float32 camera-frame joints, metres (camera2world_pytorch, float32)",
    "body_hm.npy": "(1, 15) float32 keypoint_confidence HM (§3.7)",
    "hand_features.npy": "(1, C, 64, 64) float32 stand-in for the HRNet-W32 output (highest-resolution branch)",
    "hand_heatmap_sample.npy": "(1, 42, 8, 8) float32: heatmaps[:, :, 2::8, 5::8] of the (1, 42, 64, 64) head output",
    "hand_heatmap_sums.npy": "(1, 42) float64 sums of each full heatmap",
    "hand_cells.npy": "(1, 42, 2) float64 (x̂, ŷ) heatmap cells of the sum-normalised soft-argmax (§4.2); 0-20 left hand, 21-41 right",
    "hand_keypoints.npy": "(1, 42, 2) float64 original pixels u = 16x̂ + 128, v = 16ŷ",
    "denoiser_x_t.npy": "(1, L, 171) float32 x_t fed at every recorded step",
    "denoiser_obs.npy": "(1, L, 171) float32 normalised observation; its [..., :45] is the condition input",
    "denoiser_conf.npy": "(1, L, 171) float32 per-element confidence c (body 0.995 + 0.005·HM/max, hands 1)",
    "denoiser_noise.npy": "(S, 1, L, 171) float32 the noise injected at step s (unused at t = 0)",
    "denoiser_steps.npy": "(S,) int64 the diffusion steps t recorded",
    "denoiser_x0.npy": "(S, 1, L, 171) float32 denoiser output x̂₀ (guided_forward, weight 0 = unconditional)",
    "denoiser_weight.npy": "(S, 1, L, 171) float32 w = sigmoid(0.1(t - 1000(1 - c)))",
    "denoiser_x0_blended.npy": "(S, 1, L, 171) float32 x̂₀ + (obs - x̂₀)·w",
    "denoiser_mean.npy": "(S, 1, L, 171) float32 coef1[t]·blended + coef2[t]·x_t",
    "denoiser_x_next.npy": "(S, 1, L, 171) float32 mean + (t > 0)·exp(0.5·logvar[t])·noise",
}


def compare(files, out_dir):
    bad = 0
    for name, obj in files.items():
        path = os.path.join(out_dir, name)
        if name.endswith(".pth"):
            old = torch.load(path, map_location="cpu", weights_only=True)
            sd_new, sd_old = obj["state_dict"], old["state_dict"]
            same = list(sd_new) == list(sd_old) and all(torch.equal(sd_new[k], sd_old[k]) for k in sd_new)
        else:
            old = np.load(path)
            same = old.dtype == obj.dtype and old.shape == obj.shape and np.array_equal(old, obj)
            if not same and old.shape == obj.shape:
                name += f" (max |diff| {np.abs(old.astype(np.float64) - obj.astype(np.float64)).max():.2e})"
        print(("same " if same else "DIFFERENT ") + name)
        bad += not same
    return bad


def time_full(cal_path, threads, batches, reps):
    """Full-size random-weight FisheyeViT (official widths) on the CPU: ms per frame."""
    torch.set_num_threads(threads)
    cam = Camera(cal_path)
    grid, _ = patch_grid(cam)
    net = BodyNet(FULL_BODY, grid).eval()
    randomise(net, torch.Generator().manual_seed(1))
    print(f"torch {torch.__version__}, {threads} threads; full-size FisheyeViT "
          f"({sum(p.numel() for n, p in net.named_parameters() if 'patches_2d' not in n):,} parameters)")
    for b in batches:
        x = torch.randn((b, 3, 256, 256))
        variants = [("network + soft-argmax + joints", False, False)]
        if b == 1:   # the numpy blur of 15 x 64³ voxels and the official repeated-image sampling
            variants += [("same, official repeated-image sampling", False, True),
                         ("network + joints + uncertainty (numpy blur)", True, False)]
        for label, unc, rep in variants:
            with torch.no_grad():
                run_body(net, cam, x, repeat=rep, with_uncertainty=unc)       # warm-up
                ts = []
                for _ in range(reps):
                    t0 = time.perf_counter()
                    run_body(net, cam, x, repeat=rep, with_uncertainty=unc)
                    ts.append(time.perf_counter() - t0)
            print(f"batch {b:2d} {label}: median {1000 * sorted(ts)[len(ts) // 2] / b:.0f} ms/frame, "
                  f"min {1000 * min(ts) / b:.0f} ms/frame over {reps} runs", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--calibration", default=None)
    ap.add_argument("--check", action="store_true", help="recompute and compare with the files in --out")
    ap.add_argument("--time-full", action="store_true", help="time the full-size FisheyeViT instead")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--batches", default="1,16")
    ap.add_argument("--reps", type=int, default=3)
    a = ap.parse_args()
    cal = find_calibration(a.calibration)
    if a.time_full:
        time_full(cal, a.threads, [int(b) for b in a.batches.split(",")], a.reps)
        return
    torch.set_num_threads(a.threads)
    files, report, floor = build(cal)
    print("\n".join(report))
    if any(r.startswith("FAIL") for r in report):
        sys.exit("self-checks failed; nothing written")
    if a.check:
        sys.exit(1 if compare(files, a.out) else 0)
    write(files, report, floor, cal, a.out)
    total = sum(os.path.getsize(os.path.join(a.out, f)) for f in os.listdir(a.out))
    print(f"wrote {len(files) + 1} files to {os.path.relpath(a.out)} ({total / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()

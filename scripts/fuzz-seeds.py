#!/usr/bin/env python3
"""Seed inputs for the mocap fuzz targets (fuzz/fuzz_targets/{bvh,amc,corpus}.rs), cut from
../shared/data/mocap so that they stay small: each BVH family's hierarchy with its first few
frames, CMU's ASF and the first frames of an AMC (behind the target's mode byte), and for the
corpus target a corpus built by egomocap from two of those short BVH, laid out as the target
reads it (manifest.json, two zero bytes, tracks.npz).

    scripts/fuzz-seeds.py OUT [--egomocap target/release/egomocap] [--shared ../shared]

Writes OUT/bvh, OUT/amc and OUT/corpus. Needs only the Python standard library."""
import argparse
import pathlib
import subprocess
import sys
import tempfile

FRAMES = 4  # the fuzz seeds: the hierarchy is what matters
CORPUS_FRAMES = 120  # a second of 120 frames/s takes: the corpus keeps 30 frames of each

BVH = [  # one file per naming family
    "cmu/01_01.bvh", "cmu/131_01.bvh", "adelaide/louise.bvh", "cmu-salsa/60_01_scaled.bvh",
]
BVH_DIRS = ["accad/male1", "cmu-rigs/asf-names", "cmu-rigs/charstudio-biped", "cmu-rigs/daz",
            "cmu-rigs/iclone-cc", "cmu-rigs/mocapnet-hybrid", "reactidle", "converted-from-accad"]


def short_bvh(text: str, frames: int) -> str:
    lines = text.splitlines()
    i = next(k for k, l in enumerate(lines) if l.strip().startswith("Frame Time"))
    head = [l for l in lines[:i] if not l.strip().startswith("Frames:")]
    return "\n".join(head + [f"Frames: {frames}", lines[i]] + lines[i + 1:i + 1 + frames]) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("--egomocap", default="target/release/egomocap")
    ap.add_argument("--shared", type=pathlib.Path, default=pathlib.Path("../shared"))
    a = ap.parse_args()
    mocap = a.shared / "data" / "mocap"
    files = [mocap / f for f in BVH]
    for d in BVH_DIRS:
        found = sorted((mocap / d).rglob("*.bvh"))
        if found:
            files.append(found[0])
    for sub in ("bvh", "amc", "corpus"):
        (a.out / sub).mkdir(parents=True, exist_ok=True)
    shorts = []
    for k, f in enumerate(files):
        s = short_bvh(f.read_text(errors="replace"), FRAMES)
        (a.out / "bvh" / f"{k:02}-{f.stem}.bvh").write_text(s)
        shorts.append((f.name, short_bvh(f.read_text(errors="replace"), CORPUS_FRAMES)))
    asf = (mocap / "cmu" / "01.asf").read_bytes()
    (a.out / "amc" / "asf").write_bytes(b"\x00" + asf)
    amc = (mocap / "cmu" / "01_01.amc").read_text().splitlines()
    # Header lines, then FRAMES frames of 30 lines (a frame number and 29 bones).
    first = next(k for k, l in enumerate(amc) if l.strip().isdigit())
    (a.out / "amc" / "amc").write_bytes(b"\x01" + "\n".join(amc[:first + 30 * FRAMES]).encode() + b"\n")
    with tempfile.TemporaryDirectory() as t:
        src = pathlib.Path(t) / "src"
        src.mkdir()
        for name, text in shorts[:2]:
            (src / name).write_text(text)
        out = pathlib.Path(t) / "corpus"
        subprocess.run([a.egomocap, "mocap", "corpus", "build", "--from", str(src), "--out", str(out),
                        "--seed", "0"], check=True, stdout=subprocess.DEVNULL)
        seed = (out / "manifest.json").read_bytes() + b"\x00\x00" + (out / "tracks.npz").read_bytes()
        (a.out / "corpus" / "two-clips").write_bytes(seed)
    for sub in ("bvh", "amc", "corpus"):
        n = sum(f.stat().st_size for f in (a.out / sub).iterdir())
        print(f"{sub}: {len(list((a.out / sub).iterdir()))} seeds, {n} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Decodes the Bonn archive fixtures with btf-extractor (its Ubo2003 and AtriumHdr readers) and
prints what it decoded next to each, for tests/integration/bonn_reference.rs.

Usage: python3 scripts/bonn_reference.py tests/fixtures/bonn (scripts/bonn-reference.sh runs it).
"""
import glob
import os
import sys
from importlib.metadata import version

from btf_extractor import AtriumHdr, Ubo2003

# The HDR images are compared on a grid of texels (every STEP-th row and column).
STEP = 16


def main(fixtures: str) -> None:
    for path in sorted(glob.glob(os.path.join(fixtures, "*.zip"))):
        hdr = path.endswith("_HDR.zip")
        reader = AtriumHdr if hdr else Ubo2003
        btf = reader(path)
        out = path[: -len(".zip")] + ".reference.txt"
        with open(out, "w") as f:
            f.write(
                f"# {os.path.basename(path)} decoded by btf-extractor {version('btf-extractor')}"
                f" ({reader.__name__}); RGB, rows from the top\n"
            )
            for angles in sorted(btf.angles_set):
                image = btf.angles_to_image(*angles)
                # Ubo2003 returns BGR (simplejpeg's colorspace="BGR"); AtriumHdr, whose
                # docstring says BGR too, returns imageio's RGB as it is.
                rgb = image if hdr else image[:, :, ::-1]
                h, w, _ = rgb.shape
                f.write("image %d %d %d %d %d %d\n" % (*angles, w, h))
                if hdr:
                    for y in range(0, h, STEP):
                        for x in range(0, w, STEP):
                            r, g, b = (float(c) for c in rgb[y, x])
                            f.write(f"texel {x} {y} {r:.9g} {g:.9g} {b:.9g}\n")
                else:
                    f.write("bytes " + rgb.tobytes().hex() + "\n")
        print(f"decoded {path} with btf-extractor's {reader.__name__}: {len(btf.angles_set)} images")


if __name__ == "__main__":
    main(sys.argv[1])

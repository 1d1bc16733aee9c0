#!/usr/bin/env python3
"""Check an ssdem XDMF file: every HDF DataItem names a dataset that exists in the file it
points to, with the dimensions and number type the XDMF claims; every HyperSlab lies inside
its source; the temporal collection has one grid per frame with the frame times.

    python scripts/check_xdmf.py FILE.xdmf
"""
import os
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np

KINDS = {("Float", "8"): np.float64, ("Float", "4"): np.float32, ("Int", "4"): np.int32, ("UChar", "1"): np.uint8}


def dims(s):
    return tuple(int(x) for x in s.split())


def main():
    path = sys.argv[1]
    base = os.path.dirname(os.path.abspath(path))
    root = ET.parse(path).getroot()
    bad = []
    files = {}
    checked = 0
    for item in root.iter("DataItem"):
        if item.get("Format") != "HDF":
            continue
        fname, ds = item.text.strip().split(":", 1)
        fp = os.path.join(base, fname)
        if not os.path.exists(fp):
            bad.append(f"{fname}: no such file beside the XDMF")
            continue
        f = files.setdefault(fp, h5py.File(fp, "r"))
        if ds not in f:
            bad.append(f"{fname}:{ds}: no such dataset")
            continue
        d = f[ds]
        if d.shape != dims(item.get("Dimensions")):
            bad.append(f"{ds}: shape {d.shape}, XDMF claims {item.get('Dimensions')}")
        want = KINDS.get((item.get("NumberType", "Float"), item.get("Precision", "4")))
        if want is None or d.dtype != want:
            bad.append(f"{ds}: dtype {d.dtype}, XDMF claims {item.get('NumberType')} {item.get('Precision')}")
        checked += 1
    for slab in root.iter("DataItem"):
        if slab.get("ItemType") != "HyperSlab":
            continue
        sel, src = list(slab)
        rank = len(dims(src.get("Dimensions")))
        v = np.array(dims(sel.text)).reshape(3, rank)
        start, stride, count = v
        hi = start + stride * (count - 1)
        if (start < 0).any() or (hi >= np.array(dims(src.get("Dimensions")))).any():
            bad.append(f"hyperslab {sel.text} outside {src.get('Dimensions')}")
        if tuple(count) != dims(slab.get("Dimensions")):
            bad.append(f"hyperslab count {tuple(count)} differs from its Dimensions {slab.get('Dimensions')}")
    grids = root.findall("./Domain/Grid/Grid")
    for fp, f in files.items():
        times = f["/particles/all/position/time"][...]
        if len(grids) != len(times):
            bad.append(f"{len(grids)} grids, {len(times)} frames")
        for g, t in zip(grids, times):
            if float(g.find("Time").get("Value")) != t:
                bad.append(f"grid {g.get('Name')}: time {g.find('Time').get('Value')} against {t}")
    for b in bad[:20]:
        print("BAD:", b, file=sys.stderr)
    print(f"{path}: {len(grids)} frames, {checked} HDF references " + ("all present with the claimed shapes" if not bad else f"{len(bad)} problems"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

"""Write the compact copy of the franka-touch logs that bdob-gym ships (``bdob_gym/data/franka_touch/``).

    python scripts/ship_franka_touch.py SOURCE_FOLDER

SOURCE_FOLDER holds the eight ``<id>.csv.gz`` files of MindLabZHAW/tactileGestureDetection (commit
a435b930b2e6264ad9bb447484d49d2b873b8394, dataset/labeledData/configuration1/<id>/labeled_data.csv, MIT
licence, copyright Maryam Rezayati 2023). Each row keeps the columns bdob-gym reads through the ``franka``
format (time, tau_J0..6, tau_ext0..6, q0..6, dq0..6, label), their text copied field for field (no value
is reformatted), gzipped with a fixed mtime so that the output is byte-identical on a rerun.
"""

from __future__ import annotations

import gzip
import shutil
import sys
from pathlib import Path

KEEP = ["time"] + [f"{s}{i}" for s in ("tau_J", "tau_ext", "q", "dq") for i in range(7)] + ["label"]
OUT = Path(__file__).resolve().parents[1] / "bdob_gym" / "data" / "franka_touch"


def main(source: Path) -> None:
    files = sorted(source.glob("*.csv.gz"))
    if len(files) != 8:
        raise SystemExit(f"{source}: expected the eight franka-touch files, found {len(files)}")
    OUT.mkdir(parents=True, exist_ok=True)
    for path in files:
        with gzip.open(path, "rt", newline="") as f:
            lines = f.read().splitlines()
        header = lines[0].split(",")
        index = [header.index(c) for c in KEEP]
        rows = [",".join(KEEP)]
        for line in lines[1:]:
            fields = line.split(",")
            rows.append(",".join(fields[i] for i in index))
        target = OUT / path.name
        with open(target, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0, filename="") as gz:
            gz.write(("\n".join(rows) + "\n").encode())
        print(f"{target}: {len(rows) - 1} rows, {target.stat().st_size / 1e3:.0f} kB")
    shutil.copy(source / "LICENSE", OUT / "LICENSE")


if __name__ == "__main__":
    main(Path(sys.argv[1]))

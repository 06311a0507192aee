"""Writes ``labels.csv`` for the full SHREC 2007 watertight benchmark: a folder of its 400 OFF
files ``1.off`` .. ``400.off``, whose models come in 20 classes of 20 consecutive numbers.

    python benches/shrec07_labels.py DIR        # then: depthray retrieval DIR -o OUT

The class order is the benchmark's (the same as ``../shared/datasets/shrec07-subset``'s
``labels.csv``, which lists 5 models of each class). Files may be gzipped (``N.off.gz``).
"""

from __future__ import annotations

import sys
from pathlib import Path

CLASSES = ("human", "cup", "glasses", "airplane", "ant", "chair", "octopus", "table", "teddy",
           "hand", "plier", "fish", "bird", "spring", "armadillo", "bust", "mech", "bearing",
           "vase", "fourleg")


def main(argv) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    folder = Path(argv[0])
    rows = []
    for i in range(1, 20 * len(CLASSES) + 1):
        name = next((n for n in (f"{i}.off", f"{i}.off.gz") if (folder / n).is_file()), None)
        if name is None:
            print(f"{folder}: model {i} ({i}.off or {i}.off.gz) is missing", file=sys.stderr)
            return 2
        rows.append(f"{name},{CLASSES[(i - 1) // 20]}")
    (folder / "labels.csv").write_text("file,class\n" + "\n".join(rows) + "\n")
    print(f"{folder / 'labels.csv'}: {len(rows)} models in {len(CLASSES)} classes")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

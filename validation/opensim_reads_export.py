"""Does OpenSim itself read what ``exo export --sto`` writes? (a check, not a test: it needs
an interpreter with ``pip install opensim``, which the project does not depend on).

Usage::

    .venv/bin/python validation/opensim_reads_export.py OUT_BAG --opensim-python PY

Exports the output bag, then in ``PY`` reads every file with OpenSim's ``TimeSeriesTable``
and its legacy ``Storage`` (the reader its tools use), and the XML with ``ExternalLoads``,
and compares each table, value by value, with this interpreter's parse of the same file.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

import numpy as np

from exo_io.sto_export import export_sto

_READ = r"""
import json, sys
import opensim as osim
out = {}
for f in sys.argv[1:]:
    if f.endswith(".xml"):
        el = osim.ExternalLoads(f, True)
        out[f] = {"forces": [el.get(i).getAppliedToBodyName() for i in range(el.getSize())],
                  "datafile": el.getDataFileName()}
        continue
    t = osim.TimeSeriesTable(f)
    s = osim.Storage(f)
    n = s.getColumnLabels().getSize() - 1
    rows = [[s.getStateVector(i).getTime()]
            + [s.getStateVector(i).getData().get(j) for j in range(n)]
            for i in range(s.getSize())]
    m = t.getNumColumns()
    table = [[t.getIndependentColumn()[i]] + [t.getRowAtIndex(i)[j] for j in range(m)]
             for i in range(t.getNumRows())]
    out[f] = {"labels": list(t.getColumnLabels()), "table": table, "storage": rows,
              "degrees": bool(s.isInDegrees())}
print(json.dumps(out))
"""


def main() -> int:
    """Export, read back in OpenSim, compare; print one line per file."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bag")
    ap.add_argument("--opensim-python", required=True, help="an interpreter with opensim")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        paths, notes = export_sto(args.bag, tmp)
        for n in notes:
            print(f"note: {n}")
        run = subprocess.run([args.opensim_python, "-c", _READ, *map(str, paths)],
                             capture_output=True, text=True, check=True)
        got = json.loads(run.stdout.strip().splitlines()[-1])
        ok = True
        for p in paths:
            r = got[str(p)]
            if p.suffix == ".xml":
                print(f"{p.name}: ExternalLoads on {r['forces']}, data file {r['datafile']}")
                continue
            lines = p.read_text().splitlines()
            end = lines.index("endheader")
            mine = np.loadtxt(lines[end + 2:], ndmin=2)
            for reader in ("table", "storage"):
                theirs = np.array(r[reader])
                same = theirs.shape == mine.shape and np.allclose(theirs, mine, rtol=0,
                                                                  atol=1e-12)
                ok &= same
                print(f"{p.name}: OpenSim {reader} {theirs.shape} "
                      f"{'equals' if same else 'DIFFERS FROM'} the file {mine.shape}"
                      f"{' (degrees)' if r['degrees'] else ''}")
            ok &= r["labels"] == lines[end + 1].split("\t")[1:]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

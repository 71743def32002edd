"""CT, literal and practical SMNN at 250 N m: exact sensors, Ts = 5 ms, encoder + FD + noise, all together."""

import argparse
import json
import time
from pathlib import Path

from smnn_pin.studies.practical import TABLE_CONDITIONS, TABLE_CONTROLLERS, practical_figure, practical_table

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="out/practical", help="output folder")
    p.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    p.add_argument("--cases", default="1,2", help="comma-separated paper cases")
    p.add_argument("--references", default="sinusoid,triangle", help="comma-separated references")
    p.add_argument("--conditions", default=",".join(TABLE_CONDITIONS), help="comma-separated conditions")
    p.add_argument("--substep", type=float, default=1e-4, help="RK4 step h [s] (the paper's 1e-4)")
    p.add_argument("--workers", type=int, default=2, help="processes")
    p.add_argument("--figure", default=None, help="figure path (default: OUT/practical_smnn.png)")
    p.add_argument("--figure-condition", default="exact", help="condition of the figure's run")
    p.add_argument("--no-figure", action="store_true", help="skip the figure")
    args = p.parse_args()

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    table, rows, records = practical_table(
        conditions=args.conditions.split(","),
        controllers=TABLE_CONTROLLERS,
        cases=[int(c) for c in args.cases.split(",")],
        references=args.references.split(","),
        seeds=[int(s) for s in args.seeds.split(",")],
        substep=args.substep,
        workers=args.workers,
    )
    (out / "table.md").write_text(table + "\n")
    (out / "records.json").write_text(json.dumps({"rows": rows, "records": records}, indent=1) + "\n")
    print(table)
    print(f"\n{len(records)} runs in {time.perf_counter() - start:.0f} s; wrote {out / 'table.md'}")
    if not args.no_figure:
        fig = practical_figure(
            args.figure or out / "practical_smnn.png", condition=args.figure_condition, substep=args.substep
        )
        print(f"wrote {fig}")

"""Compare two runs of scripts/bench-accuracy.sh record by record.

A record's key is every field except `value`; timing and memory records are listed, not compared
(they depend on the machine's load). Prints one line per benchmark and each differing record.
Usage: python scripts/compare_bench.py BEFORE_DIR AFTER_DIR [--max-lines N]
"""

import argparse
import json
import math
import pathlib

TIMING_WORDS = ("runtime", "throughput", "wall_s", "seconds", "per_s", "samples_per", "speedup", "rss", "memory")


def load_records(path: pathlib.Path) -> dict[tuple, object]:
    recs = json.loads(path.read_text())
    if isinstance(recs, dict):
        recs = recs.get("records", [recs])
    out = {}
    for r in recs:
        if isinstance(r, dict) and "value" in r:
            key = tuple(sorted((k, str(v)) for k, v in r.items() if k != "value" and not isinstance(v, (list, dict))))
            out[key] = r["value"]
    return out


def same_value(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("before", type=pathlib.Path)
    p.add_argument("after", type=pathlib.Path)
    p.add_argument("--max-lines", type=int, default=40, help="differing records shown per benchmark")
    args = p.parse_args()
    for f in sorted(args.before.glob("*.json")):
        g = args.after / f.name
        if not g.exists():
            print(f"{f.stem}: no run after")
            continue
        before, after = load_records(f), load_records(g)
        common = set(before) & set(after)
        timing = [k for k in common if any(w in dict(k).get("metric", "") for w in TIMING_WORDS)]
        compared = [k for k in common if k not in set(timing)]
        diffs = sorted((k for k in compared if not same_value(before[k], after[k])), key=str)
        print(
            f"{f.stem}: {len(compared) - len(diffs)} identical, {len(diffs)} differ, {len(timing)} timing "
            f"(not compared), {len(set(before) - set(after))} only before, {len(set(after) - set(before))} only after"
        )
        for k in diffs[: args.max_lines]:
            d = dict(k)
            where = " ".join(d.get(x, "") for x in ("dataset", "trial", "subject", "method") if d.get(x))
            print(f"    {where} {d.get('metric')}: {before[k]} -> {after[k]}")


if __name__ == "__main__":
    main()

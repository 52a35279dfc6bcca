"""Study-level outputs of a batch, gathered from every recording's `recording.json` (so
recordings skipped as already done are included): one row per person-day, one row per person,
the data dictionary, the batch summary, and an index of the per-person reports."""

from __future__ import annotations

import html
import json
from pathlib import Path
from urllib.parse import quote

import pandas as pd

from ..analyse.summary import dictionary_rows
from .worker import DONE_FILE

KEY_COLUMNS = [
    ("study", "person", "", "person id (the recording's path under the data folder, without extension)"),
    ("study", "recording", "", "recording id (its path under the data folder, / as __)"),
    ("study", "date", "", "local calendar date of the day (patient's zone; days cut at local midnight)"),
]


def _write(df: pd.DataFrame, base: Path) -> list[str]:
    df.to_csv(base.with_suffix(".csv"), index=False)
    df.to_parquet(base.with_suffix(".parquet"), index=False)
    return [base.with_suffix(".csv").name, base.with_suffix(".parquet").name]


def write_study(out: Path, rows: list[dict], passed: list[tuple[str, str]], wall_s: float) -> list[str]:
    study = out / "study"
    study.mkdir(exist_ok=True)
    days, persons = [], []
    for r in rows:
        if r["status"] == "error":
            continue
        rec = json.loads((out / "recordings" / r["id"] / DONE_FILE).read_text())
        days.extend(rec["day_rows"])
        persons.append(rec["person_row"])
    files = []
    files += _write(pd.DataFrame(days), study / "person_days")
    files += _write(pd.DataFrame(persons), study / "persons")
    dic = [{"table": t, "name": n, "unit": u, "definition": d} for t, n, u, d in KEY_COLUMNS] + dictionary_rows()
    files += _write(pd.DataFrame(dic), study / "data_dictionary")
    summary = pd.DataFrame(
        [
            {
                k: r.get(k)
                for k in ("id", "person", "kind", "status", "samples", "days", "issues", "seconds", "error", "path")
            }
            for r in rows
        ]
    )
    files += _write(summary, study / "batch_summary")
    pd.DataFrame(passed, columns=["path", "reason"]).to_csv(study / "passed_over.csv", index=False)
    index = [
        f"<li><a href='../recordings/{quote(r['id'])}/report.html'>{html.escape(r['person'])}</a></li>"
        for r in rows
        if r["status"] != "error" and (out / "recordings" / r["id"] / "report.html").exists()
    ]
    (study / "reports.html").write_text(
        "<!doctype html><meta charset='utf-8'><title>kinetrack study</title><h1>Reports</h1><ul>"
        + "".join(index)
        + "</ul>\n"
    )
    (study / "batch.json").write_text(json.dumps({"wall_s": wall_s, "recordings": len(rows)}, indent=1))
    return [f"study/{f}" for f in files] + ["study/passed_over.csv", "study/reports.html", "study/batch.json"]

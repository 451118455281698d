"""The paper's evaluation tables (Table II: success and hand-contact error per object and method; Table IV:
re-targeting to new distances; the task table and the azimuth sweep): their distances, the published numbers,
and the rows and files of ours from :mod:`genhoi.bench`'s trial records."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .io import atomic_write
from .config import TaskName
from .tracking.task import ResolvePolicy

if TYPE_CHECKING:
    from .bench import BenchConfig

TABLE2_DISTANCES = (1.0, 1.25, 1.5, 1.75, 2.0)
TABLE4_REFERENCE_DISTANCE = 1.5
TABLE4_DISTANCES = (0.5, 1.0, 2.0, 2.5, 3.0)

PAPER_TABLE2 = {
    "raw": ((2, 0, 1, 4), (0.54, 0.79, 1.12, 0.53)),
    "no-smoothing": ((7, 2, 2, 6), (0.32, 0.27, 0.48, 0.41)),
    "no-contact-detection": ((5, 4, 9, 7), (0.22, 0.20, 0.45, 0.22)),
    "no-inward-bias": ((4, 2, 10, 10), (0.19, 0.15, 0.41, 0.18)),
    "full": ((11, 10, 13, 12), (0.12, 0.15, 0.40, 0.20)),
}
PAPER_TABLE4_FULL = (8, 10, 8, 7, 8)  # box, offsets -1.0 … +1.5 m from 1.5 m


def table2(records: list[dict], objects, methods) -> list[dict]:
    """Rows of Table II: per method, success ``k/n`` and mean contact error per object, and averages."""
    rows = []
    for method in methods:
        row = {"method": method}
        rates, errors = [], []
        for name in objects:
            trials = [r for r in records if r["table"] == "table2" and r["method"] == method and r["object"] == name]
            wins = sum(r["success"] for r in trials)
            error = [r["hand_contact_error_m"] for r in trials if r["hand_contact_error_m"] is not None]
            row[f"{name}_success"] = f"{wins}/{len(trials)}"
            row[f"{name}_error_m"] = float(np.mean(error)) if error else float("nan")
            rates.append(wins / max(len(trials), 1))
            errors.append(row[f"{name}_error_m"])
        row["average_success"] = float(np.mean(rates))
        row["average_error_m"] = float(np.nanmean(errors)) if errors else float("nan")
        executed = [r for r in records if r["table"] == "table2" and r["method"] == method and r["object"] in objects]
        row["falls"] = f"{sum(bool(r['fell']) for r in executed)}/{len(executed)}"
        rows.append(row)
    return rows


def table4(records: list[dict], objects, distances) -> list[dict]:
    """Rows of Table IV: per object and method, successes per evaluation distance."""
    rows = []
    for name in objects:
        for method in ("raw", "full"):
            row = {"object": name, "method": "retarget" if method == "full" else "raw"}
            for distance in distances:
                trials = [r for r in records if r["table"] == "table4" and r["object"] == name and r["method"] == method
                          and abs(r["distance"] - distance) < 1e-9]  # fmt: skip
                row[f"{distance:g}m"] = f"{sum(r['success'] for r in trials)}/{len(trials)}"
            executed = [r for r in records if r["table"] == "table4" and r["object"] == name and r["method"] == method]
            row["falls"] = f"{sum(bool(r['fell']) for r in executed)}/{len(executed)}"
            rows.append(row)
    return rows


def _markdown(rows: list[dict], title: str) -> str:
    if not rows:
        return f"## {title}\n\n(no rows)\n"
    keys = list(rows[0])
    lines = [f"## {title}", "", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for row in rows:
        lines.append("| " + " | ".join(_cell(row[k]) for k in keys) + " |")
    return "\n".join(lines) + "\n"


def _cell(value) -> str:
    if isinstance(value, float):
        return "—" if not np.isfinite(value) else f"{value:.3f}"
    return str(value)


def _csv(rows: list[dict]) -> str:
    buffer = io.StringIO()
    if rows:
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return buffer.getvalue()


def task_table(records: list[dict], tasks) -> list[dict]:
    """Per task (issue 14): successes (lifted ≥ 1 s, no fall), falls, drops and the mean lift duration over the
    ``tasks`` table's records; a run that stopped before tracking counts as a miss (``not run``)."""
    rows = []
    for task in tasks:
        name = TaskName(task).value
        trials = [r for r in records if r["table"] == "tasks" and r.get("task", TaskName.LIFT.value) == name]
        executed = [r for r in trials if not r.get("error")]
        rows.append({
            "task": name,
            "success": f"{sum(r['success'] for r in trials)}/{len(trials)}",
            "falls": sum(bool(r["fell"]) for r in executed),
            "drops": sum(int(r.get("object_drops", 0)) for r in executed),
            "not_run": len(trials) - len(executed),
            "mean_lift_s": round(float(np.mean([r["lift_duration_s"] for r in trials])), 2) if trials else float("nan"),
        })  # fmt: skip
    return rows


def write_tables(records: list[dict], config: BenchConfig, out: Path) -> dict:
    """Writes ``table2.md/.csv``, ``table4.md/.csv`` and plots — or, with ``config.tasks``, ``tasks.md/.csv`` —
    and returns the rows."""
    from .io import write_png
    from .plots import bar_chart

    executed_by = f"controller {config.controller.value}" + (
        ", no re-solve" if config.resolve is ResolvePolicy.OFF else ""
    )
    if config.tasks:
        rows = task_table(records, config.tasks)
        title = (f"Tasks — box at {config.task_distance:g} m turned {config.task_object_yaw_deg:g}°, full method, "
                 f"{config.task_seeds} seeds (success = lifted ≥ 1 s without a fall; carry: also put down upright "
                 f"within 0.25 m of the target without a drop on the way; {executed_by})")  # fmt: skip
        atomic_write(out / "tasks.md", lambda tmp: tmp.write_text(_markdown(rows, title)))
        atomic_write(out / "tasks.csv", lambda tmp: tmp.write_text(_csv(rows)))
        return {"tasks": rows, "controller": config.controller.value, "resolve": config.resolve.value}
    rows2 = table2(records, config.objects, config.methods) if config.table2 else []
    for row in rows2:
        row_error = {k: v for k, v in row.items() if k.endswith("_error_m")}
        for key, value in row_error.items():
            row[key] = round(value, 3) if np.isfinite(value) else value
    paper = [
        "",
        "Paper (Table II, real G1 in MuJoCo, 15 trials per object):",
        "",
        "| method | box | chair | table | cylinder | avg success | avg error [m] |",
        "|---|---|---|---|---|---|---|",
    ]
    for method, (wins, errors) in PAPER_TABLE2.items():
        paper.append(f"| {method} | " + " | ".join(f"{w}/15, {e:.2f}" for w, e in zip(wins, errors))
                     + f" | {100 * sum(wins) / 60:.1f}% | {np.mean(errors):.2f} |")  # fmt: skip
    shown = [{**row, "average_success": f"{100 * row['average_success']:.1f}%"} for row in rows2]
    title2 = f"Table II — success rate and hand–contact point error (error in m; {executed_by})"
    text2 = _markdown(shown, title2) + "\n".join(paper) + "\n"
    if config.table2:
        atomic_write(out / "table2.md", lambda tmp: tmp.write_text(text2))
        atomic_write(out / "table2.csv", lambda tmp: tmp.write_text(_csv(rows2)))
    if rows2:
        rates = {r["method"]: [int(r[f"{o}_success"].split("/")[0]) / max(int(r[f"{o}_success"].split("/")[1]), 1)
                                for o in config.objects] + [r["average_success"]] for r in rows2}  # fmt: skip
        write_png(out / "table2_success.png", bar_chart([*config.objects, "average"], rates,
                                                        f"Table II: success rate ({executed_by})", "rate",
                                                        ymax=1.0))  # fmt: skip
        error_means = {r["method"]: [r[f"{o}_error_m"] for o in config.objects] + [r["average_error_m"]] for r in rows2}
        write_png(out / "table2_error.png", bar_chart([*config.objects, "average"], error_means,
                                                      f"Table II: hand-contact point error ({executed_by})",
                                                      "m"))  # fmt: skip
    result = {"table2": rows2, "controller": config.controller.value, "resolve": config.resolve.value}
    if config.table4:
        rows4 = table4(records, config.objects, config.table4_distances)
        note = (f"\nPaper (Table IV, box, reference at 1.5 m): ours {'/10, '.join(map(str, PAPER_TABLE4_FULL))}/10 at "
                + ", ".join(f"{d:g} m" for d in TABLE4_DISTANCES) + "; ExoActor 0/10 everywhere.\n")  # fmt: skip
        title4 = f"Table IV — steerable re-targeting to new object distances (successes; {executed_by})"
        text4 = _markdown(rows4, title4) + note
        atomic_write(out / "table4.md", lambda tmp: tmp.write_text(text4))
        atomic_write(out / "table4.csv", lambda tmp: tmp.write_text(_csv(rows4)))
        result["table4"] = rows4
    if config.azimuths:
        rows = []
        for name in config.objects:
            row = {"object": name}
            for azimuth in config.azimuths:
                trials = [
                    r for r in records if r["table"] == "azimuth" and r["object"] == name and r["azimuth"] == azimuth
                ]
                row[f"{azimuth:g}°"] = f"{sum(r['success'] for r in trials)}/{len(trials)}"
            rows.append(row)
        title = f"Camera azimuth sweep (full; {executed_by})"
        atomic_write(out / "azimuth.md", lambda tmp: tmp.write_text(_markdown(rows, title)))
        result["azimuth"] = rows
    return result


__all__ = [
    "TABLE2_DISTANCES",
    "TABLE4_REFERENCE_DISTANCE",
    "TABLE4_DISTANCES",
    "PAPER_TABLE2",
    "PAPER_TABLE4_FULL",
    "table2",
    "table4",
    "task_table",
    "write_tables",
]

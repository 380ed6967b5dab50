"""docs/status.md: every target the project has set itself, its measured value, met or missed.

    python -m parsph.benchmarks.status --markdown docs/status.md     # from docs/targets.toml and the CSVs

The targets are docs/targets.toml, one `[[target]]` each:

    issue = 17                        # the issue that set it
    what = "Taylor–Green Re = 100, L1 of |v| at 50², ≤ PySPH EDAC's"
    csv = "docs/accuracy/pysph_compare.csv"
    where = { code = "parsph", resolution = "50" }      # the row: columns equal to these (as text; a list: any of them)
    value = "speed_L1"                # an expression of the row's columns (parsph.expressions)
    relative = { where = { code = "PySPH", scheme = "EDAC", resolution = "50" }, value = "speed_L1" }
    target = "<= 1"                   # <=, >=, < or > and a number; or "falls" (see below)
    noise = 0.15                      # optional: the relative spread of a timing; within it of the bound: "within noise"
    format = ".3g"                    # optional
    section = "accuracy-convergence.md#..."   # where the measurement is explained

`relative` divides the value by another row's (of its own `csv`, default the target's). `target = "falls"` takes every row of `where`,
ordered by `over` (a column, or an expression of the columns: `1/dx`; rows without the value's columns are left out), and is met when
the value falls at every step. A target without
`csv` is open: set, not yet measured. Which command wrote a CSV, when and on which commit is
docs/measured.json (parsph.reporting.record_measurement).
"""
import argparse
import json
import operator
import pathlib
import tomllib

from parsph.reporting import read_csv, table, write_generated
from parsph.expressions import compile_expression

ROOT = pathlib.Path(__file__).resolve().parents[2]
COMPARE = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt}


def _rows(csv_path, where, root):
    rows = read_csv(root / csv_path)
    def match(r, k, v):
        return str(r.get(k, "")) in ([str(x) for x in v] if isinstance(v, list) else [str(v)])
    return [r for r in rows if all(match(r, k, v) for k, v in (where or {}).items())]


def _one(csv_path, where, root, what):
    rows = _rows(csv_path, where, root)
    if len(rows) != 1:
        raise ValueError(f"target '{what}': {len(rows)} rows of {csv_path} match {where} (need exactly one)")
    return rows[0]


def _value(row, expr):
    e = compile_expression(expr, names=list(row))
    return float(e(**{k: row[k] for k in e.names}))


def evaluate(t, root=ROOT):
    """(value text, verdict) of one target: verdict is met, missed, within noise or open."""
    fmt = t.get("format", ".3g")
    if "csv" not in t:
        return "—", "open"
    if t["target"] == "falls":
        columns = {k for r in read_csv(root / t["csv"]) for k in r}
        names = compile_expression(t["value"], names=columns).names
        rows = sorted((r for r in _rows(t["csv"], t.get("where"), root) if all(n in r for n in names)),
                      key=lambda r: _value(r, t["over"]))
        vals = [_value(r, t["value"]) for r in rows]
        text = " → ".join(format(v, fmt) for v in vals)
        ok = len(vals) > 1 and all(b < a for a, b in zip(vals, vals[1:]))
        return text, "met" if ok else "missed"
    v = _value(_one(t["csv"], t.get("where"), root, t["what"]), t["value"])
    if "relative" in t:
        rel = t["relative"]
        v /= _value(_one(rel.get("csv", t["csv"]), rel["where"], root, t["what"]), rel["value"])
    op, bound = t["target"].split()
    bound = float(bound)
    if v != v:            # the CSV says it could not be measured from its runs (a NaN): still open
        return "not measurable yet", "open"
    if COMPARE[op](v, bound):
        verdict = "met"
    elif t.get("noise") and abs(v - bound) <= t["noise"] * abs(bound):
        verdict = "within noise"
    else:
        verdict = "missed"
    return format(v, fmt), verdict


def render(targets, measured, root=ROOT):
    """The markdown of the status page: the summary line, the measured targets' table, and
    the open targets (set, not yet measured) by issue."""
    body, counts, open_ = [], {}, {}
    for t in targets:
        value, verdict = evaluate(t, root)
        counts[verdict] = counts.get(verdict, 0) + 1
        if verdict == "open":
            open_.setdefault(t["issue"], []).append(t["what"])
            continue
        m = measured.get(t["csv"], {})
        when = f"{m['date']} `{m['commit']}`" if m else "not recorded"
        page = t.get("section", "")
        link = f"[{page.split('#')[0].removesuffix('.md')}]({page})" if page else ""
        mark = {"met": "met", "missed": "**missed**", "within noise": "within noise"}[verdict]
        body.append([str(t["issue"]), t["what"].replace("|", "\\|"),
                     t["target"].replace("<=", "≤").replace(">=", "≥"), value, mark, when, link])
    summary = ", ".join(f"{counts.get(k, 0)} {k}" for k in ("met", "within noise", "missed", "open"))
    text = f"{len(targets)} targets: {summary}.\n\n" + table(
        ["issue", "target", "bound", "measured", "verdict", "run", "page"], body)
    if open_:
        text += "\n\nOpen (set by an issue, not yet measured):\n\n" + "\n".join(
            f"- issue {i}: " + "; ".join(w.replace("|", "\\|") for w in whats) for i, whats in open_.items())
    return text


def load(root=ROOT):
    targets = tomllib.loads((root / "docs" / "targets.toml").read_text())["target"]
    path = root / "docs" / "measured.json"
    return targets, (json.loads(path.read_text()) if path.exists() else {})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--markdown", default=None, help="write the table between the STATUS markers of this file")
    args = ap.parse_args(argv)
    root = pathlib.Path.cwd() if (pathlib.Path.cwd() / "docs" / "targets.toml").exists() else ROOT
    text = render(*load(root), root=root)
    print(text)
    if args.markdown:
        write_generated(args.markdown, "STATUS", text, "python -m parsph.benchmarks.status --markdown "
                        + args.markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

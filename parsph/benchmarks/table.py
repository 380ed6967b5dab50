"""A markdown table from the CSV a study or benchmark wrote, so that a table in docs/ is
regenerated from its measurement instead of typed.

    python -m parsph.benchmarks.table CSV [CSV ...] --columns "n=resolution,CFL=cfl,KSP=ksp:.1f,..."
           [--where KEY=VALUE ...] [--knobs k1,k2,...] --markdown FILE --marker NAME

--columns: comma-separated (with --pivot: semicolon-separated) `Header=column[:format]` (format a Python format spec; default:
integers as they are, other numbers to 4 significant digits). Special columns: `@knob` and
`@value` (the first of --knobs that the row sets, and its value; "baseline" where it sets
none: a `parsph.studies.study --one-at-a-time` CSV), `@ratio:column` (the row's value over the mean
of that column), `@base:column` (over its mean on the baseline rows), `@first:column` (over
the first row's), `@per:A/B*F` (column A
over column B times the number F, as an integer), `@efficiency:RATE/RANKS@GROUP` ((RATE /
RANKS) over the RATE of the 1-rank row with the same GROUP value), `outcome` (`stable`, or the stop's text, shortened). --where keeps the rows
whose column equals the value (as text; KEY~TEXT: contains it, KEY!~TEXT: does not). --pivot ROW,COL with --cell FORMAT makes one line
per value of column ROW and, for each `Header=>VALUE` of --columns, the cell FORMAT (a
str.format of the row where COL is VALUE, e.g. "{precision:.3f} / {recall:.3f}"; `@row` is the
ROW value). The table goes between `<!-- BEGIN NAME -->` and
`<!-- END NAME -->` of --markdown, headed by this command.
"""
import argparse
import csv
import sys


def _num(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _fmt(v, spec=None):
    if v in (None, ""):
        return ""
    x = _num(v)
    if x is None:
        return str(v)
    if spec:
        return format(x, spec)
    if x == int(x) and abs(x) < 1e7 and "." not in str(v).rstrip("0").rstrip(".") and "e" not in str(v):
        return str(int(x))
    return f"{x:.4g}"


def build(rows, columns, knobs=()):
    """(header, body) of the table."""
    header, body = [c.rsplit("=", 1)[0] for c in columns], []
    specs = [c.rsplit("=", 1)[1] if "=" in c else c for c in columns]
    means = {}
    base = [r for r in rows if not any(r.get(k, "") != "" for k in knobs)]
    for s in specs:
        if s.startswith(("@ratio:", "@base:")):
            col = s.split(":", 1)[1]
            vals = [_num(r.get(col)) for r in (base if s.startswith("@base:") else rows) if _num(r.get(col)) is not None]
            means[s] = sum(vals) / len(vals) if vals else float("nan")
        elif s.startswith("@first:"):
            x = _num(rows[0].get(s.split(":", 1)[1])) if rows else None
            means[s] = x if x is not None else float("nan")
    for r in rows:
        knob = next((k for k in knobs if r.get(k, "") != ""), None)
        line = []
        for s in specs:
            col, _, fmt = (s.partition(":") if not s.startswith(("@ratio:", "@base:", "@first:", "@per:", "@efficiency:"))
                           else (s, "", ""))
            if col == "@knob":
                line.append(f"`{knob}`" if knob else "baseline")
            elif col == "@value":
                line.append(_fmt(r.get(knob)) if knob else "")
            elif col.startswith(("@ratio:", "@base:", "@first:")):
                x = _num(r.get(col.split(":", 1)[1]))
                line.append(f"{x / means[col]:.2f}" if x is not None and means[col] else "")
            elif col.startswith("@per:"):
                num, _, rest = col[5:].partition("/")
                den, _, fac = rest.partition("*")
                a, b = _num(r.get(num)), _num(r.get(den))
                line.append(f"{a / b * float(fac or 1):,.0f}" if a is not None and b else "")
            elif col.startswith("@efficiency:"):
                rate, _, rest = col[12:].partition("/")
                ranks, _, group = rest.partition("@")
                one = next((q for q in rows if q.get(group) == r.get(group) and _num(q.get(ranks)) == 1), None)
                x, p = _num(r.get(rate)), _num(r.get(ranks))
                line.append(f"{x / p / _num(one[rate]):.2f}" if one and x is not None and p else "")
            elif col == "outcome":
                o = r.get("outcome", "")
                line.append(o if o in ("", "stable") else o[:90].replace("|", "\\|"))
            else:
                line.append(_fmt(r.get(col), fmt or None))
        body.append(line)
    return header, body


def pivot(rows, key, col, cell, columns):
    """(header, body) of a pivot: a line per value of `key`, a cell per `Header=>VALUE` of `col`."""
    header = [c.split("=>", 1)[0] for c in columns]
    specs = [c.split("=>", 1)[1] for c in columns]
    keys = list(dict.fromkeys(r[key] for r in rows))
    body = []
    for k in keys:
        line = []
        for sp in specs:
            if sp == "@row":
                line.append(k)
                continue
            r = next((r for r in rows if r[key] == k and r[col] == sp), None)
            line.append(cell.format(**{a: (_num(v) if _num(v) is not None else v) for a, v in r.items()})
                        if r else "")
        body.append(line)
    return header, body


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", nargs="+", help="rows of these CSVs, in order")
    ap.add_argument("--columns", required=True)
    ap.add_argument("--where", action="append", default=[], metavar="KEY=VALUE|KEY~TEXT|KEY!~TEXT")
    ap.add_argument("--knobs", default="", help="the columns @knob and @value look at, in order")
    ap.add_argument("--pivot", default=None, metavar="ROW,COL")
    ap.add_argument("--cell", default=None, help="with --pivot: the cell's str.format")
    ap.add_argument("--markdown", default=None)
    ap.add_argument("--marker", default=None)
    args = ap.parse_args(argv)
    from parsph.reporting import table, write_generated
    rows = [r for path in args.csv for r in csv.DictReader(open(path, newline=""))]
    for w in args.where:
        if "!~" in w:
            k, _, v = w.partition("!~")
            rows = [r for r in rows if v not in r.get(k, "")]
        elif "~" in w:
            k, _, v = w.partition("~")
            rows = [r for r in rows if v in r.get(k, "")]
        else:
            k, _, v = w.partition("=")
            rows = [r for r in rows if r.get(k, "") == v]
    columns = [c.strip() for c in args.columns.split(";" if args.pivot else ",")]
    if args.pivot:
        key, col = args.pivot.split(",")
        header, body = pivot(rows, key, col, args.cell, columns)
    else:
        header, body = build(rows, columns, [k for k in args.knobs.split(",") if k])
    text = table(header, body)
    if args.markdown:
        if not args.marker:
            ap.error("--markdown needs --marker")
        write_generated(args.markdown, args.marker, text,
                        "python -m parsph.benchmarks.table " + " ".join(f"'{a}'" if set(a) & set(" |!<>~;()") else a
                                                                        for a in (argv or sys.argv[1:])))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Which numerics each shipped case runs, and where they come from (issue 35, "one default
formulation"): per case, the resolved [model] regularisation, the keys of the standard
regularisation its file sets itself, and its resolved numerics; a last row sums the periodic
cases (keys set by their files, distinct formulations among them). Reads the case files only.

    python -m parsph.benchmarks.formulation [--csv docs/accuracy/default_formulation.csv]
"""
import argparse
import tomllib

from parsph.case.regularisation import STANDARD, STANDARD_FLUID

NUMERICS = ("kernel.name", "kernel.support", "shifting.coefficient", "shifting.energy", "shifting.tensile",
            "closure.damping", "closure.filter", "time.cfl", "time.cfl_force", "time.integrator",
            "physics.hyperviscosity")


def rows():
    from parsph.case import list_cases, load_case
    from parsph.case.loader import find_case
    out = []
    for name, _ in list_cases():
        path = find_case(name)
        case, raw = load_case(path), tomllib.loads(open(path).read())
        own = [f"{s}.{k}" for s, k in STANDARD if k in raw.get(s, {})]
        own += [f"fluid.{k}" for k in STANDARD_FLUID if any(k in b for b in raw.get("fluid", []))]
        periodic = all(case.domain.periodic) and not case.walls.blocks and not case.free_surface.detect
        out.append({"case": name, "periodic": periodic, "regularisation": case.model.regularisation,
                    "keys_set": len(own), "set_by_file": " ".join(own),
                    "numerics": "; ".join([f"{k}={case.get(k)}" for k in NUMERICS]
                                          + [f"fluid.{k}={sorted({getattr(b, k) for b in case.fluid})}"
                                             for k in STANDARD_FLUID])})
    per = [r for r in out if r["periodic"]]
    out.append({"case": "all periodic", "periodic": True, "regularisation": ",".join(sorted({r["regularisation"] for r in per})),
                "keys_set": sum(r["keys_set"] for r in per), "set_by_file": "",
                "numerics": f"{len({r['numerics'] for r in per})} distinct", "distinct": len({r["numerics"] for r in per})})
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)
    table = rows()
    for r in table:
        print(f"{r['case']:>20}  {r['regularisation']:>9}  keys set {r['keys_set']}  {r['numerics']}")
    if args.csv:
        from parsph.reporting import write_csv
        write_csv(args.csv, table, argv)
    return table


if __name__ == "__main__":
    main()

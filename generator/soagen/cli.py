"""The ``soagen`` command: a thin layer over the pipeline. Bad input exits with status 2."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from soagen.schema import SCHEMA
from soagen.topology import Topology, TopologyError, load_topology


def _progress(start: float):  # type: ignore[no-untyped-def]
    def say(message: str) -> None:
        print(f"[{time.perf_counter() - start:7.2f} s] {message}", file=sys.stderr, flush=True)

    return say


def cmd_generate(args: argparse.Namespace) -> int:
    from soagen.pipeline import generate  # heavy imports only when generating

    out = Path(args.out) if args.out else None
    start = time.perf_counter()
    say = _progress(start) if not args.quiet else None
    if out is None:
        out = Path("generated") / load_topology(args.topology).name
    topology = generate(args.topology, out, backend=args.backend, progress=say)
    print(
        f"wrote {out}/ ({topology.name}: {topology.nv} DOF) in {time.perf_counter() - start:.1f} s"
    )
    return 0


def info_table(topology: Topology) -> str:
    """A text table of arms, links, joints and DOF."""
    rows = [("arm", "link", "joint", "type", "DOF", "coordinates", "actuated", "spring/damper")]
    for arm in topology.arms:
        for link in arm.links:
            j = link.joint
            passive = any(v != 0.0 for v in (*j.stiffness, *j.damping))
            rows.append(
                (
                    arm.name,
                    link.name,
                    j.name,
                    j.kind,
                    str(j.nv),
                    ", ".join(j.dof_names) or "-",
                    "yes" if j.actuated else "no",
                    "yes" if passive else "no",
                )
            )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    summary = (
        f"{topology.name}: {len(topology.arms)} arm(s), {topology.nv} joint DOF "
        f"(all independent: no closed chains), {len(topology.actuated_dofs)} input(s), "
        f"{len(topology.parameters)} parameter(s)"
    )
    return "\n".join([summary, "", *lines])


def cmd_info(args: argparse.Namespace) -> int:
    print(info_table(load_topology(args.topology)))
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    print(json.dumps(SCHEMA, indent=2, sort_keys=True))
    return 0


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="soagen",
        description="Symbolic Spatial Operator Algebra dynamics: topology file -> "
        "CasADi Functions and C code.",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="generate a model folder from a topology file")
    g.add_argument("topology", help="topology YAML file (see docs/topology.md)")
    g.add_argument("--out", help="output folder (default: generated/<model name>)")
    g.add_argument(
        "--backend",
        choices=("casadi", "sympy"),
        default="casadi",
        help="sympy also writes the simplified equations as LaTeX and text",
    )
    g.add_argument("--quiet", action="store_true", help="no progress messages")
    g.set_defaults(run=cmd_generate)
    i = sub.add_parser("info", help="print a table of arms, joints and DOF")
    i.add_argument("topology")
    i.set_defaults(run=cmd_info)
    s = sub.add_parser("schema", help="print the JSON Schema of topology files")
    s.set_defaults(run=cmd_schema)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``soagen`` console script."""
    args = parser().parse_args(argv)
    try:
        return int(args.run(args))
    except TopologyError as exc:
        print(f"soagen: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(
            f"soagen: {exc.filename or ''}: {exc.strerror or exc} (check the path and permissions)",
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":
    raise SystemExit(main())

"""Closed-chain forward dynamics three ways, in one run: generated, KKT, reduced order.

    python3 benchmarks/closed_chain_methods.py

For examples/two_arms_box.yaml and examples/five_bar.yaml:

* **generated**: ``soagen.pipeline.generate`` into a temporary folder, loaded with
  ``soagen.runtime.model.load_model``; ``functions["fd"](q, qd, tau, p)`` (the closed-form
  six-step dynamics, evaluated by the CasADi virtual machine, called from Python);
* **KKT**: ``soagen.reference.numeric_closure.ClosedChainNumeric.forward_dynamics`` (numpy; load as
  a free body, null-space solution of the KKT system);
* **reduced order**: ``soagen.reference.reduced_order.ReducedOrderModel.forward_dynamics`` (numpy;
  paper 000 section III.A, SVD of every tip Jacobian).

Each is timed call by call (``time.perf_counter_ns``) over ``CALLS`` calls cycling
through random consistent states (``project_consistent``); the median per call (us) and
its ratio to the generated function are printed, then the largest ``|qdd|`` differences
(rad/s^2) between the methods over those states. The row "numpy inputs only" times the
kinematic and dynamic quantities both numpy methods evaluate before solving (``M``,
``C``, ``T``, ``G``, ``gamma``, ``M_c``, ``b_c``); the rest of their time is the solve
itself. No assertion is made on any time.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "generator"))

from soagen.pipeline import generate  # noqa: E402
from soagen.reference.numeric_closure import ClosedChainNumeric  # noqa: E402
from soagen.reference.reduced_order import ReducedOrderModel  # noqa: E402
from soagen.runtime.model import load_model  # noqa: E402

EXAMPLES = ("two_arms_box", "five_bar")
N_STATES = 20
CALLS = {"generated": 5000, "KKT": 500, "reduced order": 500, "numpy inputs only": 500}
SEED = 11

State = tuple[np.ndarray, np.ndarray, np.ndarray]


def consistent_states(chain: ClosedChainNumeric, count: int, seed: int) -> list[State]:
    """Random consistent ``(q, qd, tau)`` near the zero pose (q in rad, qd in rad/s)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        q, qd = chain.project_consistent(0.3 * rng.normal(size=chain.nv), rng.normal(size=chain.nv))
        out.append((q, qd, rng.normal(size=len(chain.tree.actuated))))
    return out


def median_ns(
    call: Callable[[np.ndarray, np.ndarray, np.ndarray], object], states: list[State], calls: int
) -> float:
    """Median wall time (ns) of one ``call(q, qd, tau)``, cycling through ``states``."""
    for q, qd, tau in states[:3]:  # warm-up
        call(q, qd, tau)
    times = []
    for k in range(calls):
        q, qd, tau = states[k % len(states)]
        t0 = time.perf_counter_ns()
        call(q, qd, tau)
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times)


def run(name: str, tmp: Path) -> None:
    """Generate, time and compare the three methods on ``examples/<name>.yaml``."""
    topology_file = ROOT / "examples" / f"{name}.yaml"
    topology = generate(topology_file, tmp / name)
    model = load_model(tmp / name)
    fd, p = model.functions["fd"], model.parameter_defaults
    chain = ClosedChainNumeric(topology)
    reduced = ReducedOrderModel(topology)
    states = consistent_states(chain, N_STATES, SEED)

    methods: dict[str, Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]] = {
        "generated": lambda q, qd, tau: np.asarray(fd(q, qd, tau, p)).reshape(-1),
        "KKT": lambda q, qd, tau: chain.forward_dynamics(q, qd, tau)[0],
        "reduced order": lambda q, qd, tau: reduced.forward_dynamics(q, qd, tau)[0],
    }
    qdd = {label: np.array([call(*s) for s in states]) for label, call in methods.items()}

    def inputs(q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> None:
        """What KKT and reduced order both evaluate first: M, C, T, G, gamma, M_c, b_c."""
        chain.tree.mass_matrix(q)
        chain.tree.bias_forces(q, qd)
        chain.tree.joint_forces(q, qd, tau)
        chain.constraint_jacobian(q)
        chain.constraint_bias(q, qd)
        chain.load_mass_matrix(q)
        chain.load_bias_forces(q, qd)

    timed: dict[str, Callable[[np.ndarray, np.ndarray, np.ndarray], object]] = {
        **methods,
        "numpy inputs only": inputs,
    }
    times = {label: median_ns(call, states, CALLS[label]) for label, call in timed.items()}
    ranks = sorted({tuple(a.rank for a in reduced.rank_profile(q)) for q, _, _ in states})
    smin = min(
        a.singular_values[a.rank - 1] / a.singular_values[0]
        for q, _, _ in states
        for a in reduced.rank_profile(q)
    )

    print(
        f"\n{name}: {topology.nv} joints, {len(chain.grasps)} grasps, "
        f"{N_STATES} consistent states; arm ranks {ranks}, min s_min/s_max {smin:.1e}"
    )
    print(f"  {'method':18s} {'median / call':>14s} {'ratio to generated':>19s} {'calls':>6s}")
    for label, ns in times.items():
        print(
            f"  {label:18s} {ns / 1000:11.1f} us {ns / times['generated']:18.1f}x {CALLS[label]:6d}"
        )
    scale = float(np.abs(qdd["KKT"]).max())
    print(f"  largest |qdd| difference over the states (max |qdd_KKT| = {scale:.3g} rad/s^2):")
    for a, b in (("generated", "KKT"), ("reduced order", "KKT"), ("reduced order", "generated")):
        diff = float(np.abs(qdd[a] - qdd[b]).max())
        print(f"    {a:>13s} - {b:<9s} {diff:10.3e} rad/s^2  ({diff / scale:.1e} relative)")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for name in EXAMPLES:
            run(name, Path(tmp))


if __name__ == "__main__":
    main()

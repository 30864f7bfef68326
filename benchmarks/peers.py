"""Forward dynamics of the benchmark systems: soagen's generated code against its peers.

    python3 -m pip install -e ".[test,bench]" && python3 benchmarks/peers.py [--quick]

Systems: the 7-link arm (a tree), two 6-DOF arms holding a box, three 6-DOF arms holding a
free load, the two-wheeled cart. For each, one forward-dynamics evaluation (state and
input -> all joint accelerations and the constraint forces) is timed, median of many
calls, in ONE run, and every figure is printed as a ratio to soagen's generated C called in
a C loop (gcc -O2):

* generated C in a C loop (-O2; -O3 -march=native);
* the same C from Python: soagen.runtime.model.FastFunction (buffers bound once) and its batched
  entry point (per state), and casadi.external on the compiled library;
* the same casadi.Function in the CasADi virtual machine: single calls (numpy inputs) and
  ``map`` over 1000 states (per state);
* soagen's numerical solution (numpy: Featherstone tree; KKT for closed chains);
* Pinocchio 4.1 from Python: ``pin.aba`` (tree) or ``pin.constraintDynamics`` with 6D loop
  constraints (closed chains; proximal settings mu = 0, one iteration, as for a full-rank
  closure; the cart has no Pinocchio model: Pinocchio has no rolling contact); and the
  same in a C++ loop (benchmarks/pinloop.cpp, built against the pin wheel's library);
* MuJoCo ``mj_forward`` on an equivalent MJCF model (trees; closed chains as ``weld``
  equalities: soft constraints, so its accelerations differ from the exact ones);
* for the cart, sympy.physics.mechanics (Kane) lambdified, and its derivation time.

Per model it also prints the generation time and peak memory (a fresh process), the gcc
compile time of the model's C at -O1/-O2/-O3, the operation count of ``fd`` and its
op-count limit: operations divided by this CPU's measured scalar throughput (a C kernel of
independent multiply-adds, not vectorised), beside the measured C time.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from timing import c_loop_ns, compile_object, generation_cost, python_ns  # noqa: E402

from soagen.codegen.build import operation_count  # noqa: E402
from soagen.model.parse import load_topology  # noqa: E402
from soagen.model.topology import Topology  # noqa: E402
from soagen.pipeline import generate  # noqa: E402
from soagen.reference.numeric import NumericModel  # noqa: E402
from soagen.reference.numeric_closure import ClosedChainNumeric  # noqa: E402
from soagen.runtime.model import FastFunction, compile_fast_library, load_model  # noqa: E402

SYSTEMS = (
    "seven_link_arm",
    "two_arms_box",
    "three_arms_load",
    "two_wheeled_cart",
    "two_pandas_box",
)
THROUGHPUT_KERNEL = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
int main(void) {
  volatile double seed = 1.000000001;
  double a0 = seed, a1 = seed, a2 = seed, a3 = seed, a4 = seed, a5 = seed, a6 = seed, a7 = seed;
  const double m = 0.999999999, c = 1e-9;
  struct timespec t0, t1;
  long n = 200000000L;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (long i = 0; i < n; ++i) {
    a0 = a0 * m + c; a1 = a1 * m + c; a2 = a2 * m + c; a3 = a3 * m + c;
    a4 = a4 * m + c; a5 = a5 * m + c; a6 = a6 * m + c; a7 = a7 * m + c;
  }
  clock_gettime(CLOCK_MONOTONIC, &t1);
  double s = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
  printf("%.6e %g\n", 16.0 * n / s, a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7);
  return 0;
}
"""


def scalar_throughput(tmp: Path) -> float:
    """Scalar floating-point operations per second (8 independent multiply-add chains)."""
    src, exe = tmp / "throughput.c", tmp / "throughput"
    src.write_text(THROUGHPUT_KERNEL)
    subprocess.run(["gcc", "-O2", "-fno-tree-vectorize", "-ffp-contract=off", str(src), "-o",
                    str(exe)], check=True)  # fmt: skip
    runs = [float(subprocess.run([str(exe)], capture_output=True, text=True, check=True)
                  .stdout.split()[0]) for _ in range(3)]  # fmt: skip
    return max(runs)


@dataclass
class State:
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray


def benchmark_state(topology: Topology, closed: ClosedChainNumeric | None) -> State:
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.3, 0.3, len(topology.position_names))
    qd = rng.normal(size=len(topology.state_dofs))
    if topology.contact_names:  # the cart: contacts d apart, on the axle line
        q[8:] = [0.0, 0.3, 0.0, -0.3]
    if closed is not None:
        q, qd = closed.project_consistent(q, qd)
    return State(q, qd, rng.normal(size=len(topology.input_names)))


def pinocchio_call(topology: Topology, s: State) -> Callable[[], object] | None:
    """pin.aba or pin.constraintDynamics at state s, or None (no Pinocchio model)."""
    import pinocchio as pin

    from tests.peers.pin_model import build_pin_closed_chain, build_pin_reference

    if topology.contact_names:
        return None
    if not topology.loads:
        ref = build_pin_reference(topology)
        data, tau_j = ref.model.createData(), ref.joint_forces(s.q, s.qd, s.tau)
        return lambda: pin.aba(ref.model, data, s.q, s.qd, tau_j)
    chain = build_pin_closed_chain(topology)
    model, settings = chain.reference.model, pin.ProximalSettings(1e-12, 0.0, 1)
    tau_j = chain.reference.joint_forces(s.q, s.qd, s.tau)
    return lambda: pin.constraintDynamics(model, chain.data, s.q, s.qd, tau_j,
                                          chain.constraint_models, chain.constraint_datas,
                                          settings)  # fmt: skip


def build_pinocchio_loop(tmp: Path) -> Path | None:
    """Compile benchmarks/pinloop.cpp against the pin wheel's C++ library (~1.5 min)."""
    import pinocchio as pin

    prefix = Path(pin.__file__).resolve().parents[4]  # .../cmeel.prefix
    eigen = Path(ca.__file__).resolve().parent / "include" / "eigen3"
    exe = tmp / "pinloop"
    flags = ["-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
             "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30"]  # fmt: skip
    lib = prefix / "lib"
    command = ["g++", "-O2", "-DNDEBUG", "-std=c++17", *flags, f"-I{prefix / 'include'}",
               f"-I{eigen}", str(ROOT / "benchmarks" / "pinloop.cpp"), "-o", str(exe),
               f"-L{lib}", "-lpinocchio_default", f"-Wl,-rpath,{lib}"]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True)
    return exe if done.returncode == 0 else None


def pinocchio_cpp_ns(topology: Topology, s: State, exe: Path, tmp: Path) -> float | None:
    """Median ns of pinocchio::aba / constraintDynamics in a C++ loop (benchmarks/pinloop.cpp)."""
    from tests.peers.pin_model import build_pin_closed_chain, build_pin_reference

    if topology.contact_names:
        return None
    if topology.loads:
        chain = build_pin_closed_chain(topology)
        ref, constraints = chain.reference, list(chain.constraint_models)
    else:
        ref, constraints = build_pin_reference(topology), []
    model = ref.model

    def se3(m: object) -> str:
        return " ".join(f"{v:.17g}" for v in [*m.rotation.ravel(), *m.translation])  # type: ignore[attr-defined]

    lines = []
    for i in range(1, model.njoints):
        axis = model.joints[i].extract().axis
        inertia = model.inertias[i]
        lines.append(f"J {model.parents[i]} {' '.join(f'{v:.17g}' for v in axis)} "
                     f"{se3(model.jointPlacements[i])} {inertia.mass:.17g} "
                     f"{' '.join(f'{v:.17g}' for v in inertia.lever)} "
                     f"{' '.join(f'{v:.17g}' for v in inertia.inertia.ravel())}")  # fmt: skip
    for cm in constraints:
        lines.append(f"C {cm.joint1_id} {se3(cm.joint1_placement)} {cm.joint2_id} "
                     f"{se3(cm.joint2_placement)}")  # fmt: skip
    tau = ref.joint_forces(s.q, s.qd, s.tau)
    lines.append("S " + " ".join(f"{v:.17g}" for v in [*s.q, *s.qd, *tau]))
    path = tmp / f"{topology.name}.pinmodel"
    path.write_text("\n".join(lines) + "\n")
    medians = []  # the lowest of three runs' medians, as timing.c_loop_ns for soagen's C
    for _ in range(3):
        out = subprocess.run([str(exe), str(path)], capture_output=True, text=True, check=True)
        medians.append(float(out.stdout.split()[0]))
    return min(medians)


WELD_SOFTNESS = 'solref="0.002 1" solimp="0.9999 0.9999 0.001"'
"""The stiffest weld MuJoCo takes at a 1 ms step (its constraints stay regularised)."""


def mjcf(topology: Topology) -> str:
    """An MJCF model of a tree or rigid-grasp closed chain (weld equalities), at defaults."""
    from soagen.model.expressions import evaluate_float
    from soagen.reference.spatial_np import rpy_matrix

    env = topology.parameter_defaults

    def vec(v: object) -> str:
        return " ".join(f"{evaluate_float(x, env):.9g}" for x in v)  # type: ignore[union-attr]

    def rotation(rpy: object) -> np.ndarray:
        return rpy_matrix(*(evaluate_float(x, env) for x in rpy))  # type: ignore[union-attr]

    def quat(rpy: object) -> str:
        return matrix_quat(rotation(rpy))

    def matrix_quat(R: np.ndarray) -> str:
        w = np.sqrt(max(1e-16, 1 + np.trace(R))) / 2
        x, y, z = (
            (R[2, 1] - R[1, 2]) / (4 * w),
            (R[0, 2] - R[2, 0]) / (4 * w),
            (R[1, 0] - R[0, 1]) / (4 * w),
        )
        return f"{w:.12g} {x:.12g} {y:.12g} {z:.12g}"

    def inertial(mass: object, com: object, inertia: object) -> str:
        rows = inertia.rows()  # type: ignore[attr-defined]
        full = [rows[0][0], rows[1][1], rows[2][2], rows[0][1], rows[0][2], rows[1][2]]
        m = max(1e-9, evaluate_float(mass, env))  # type: ignore[arg-type]
        diag = " ".join(f"{max(1e-9, evaluate_float(v, env)):.9g}" if i < 3 else
                        f"{evaluate_float(v, env):.9g}" for i, v in enumerate(full))  # fmt: skip
        return f'<inertial pos="{vec(com)}" mass="{m:.9g}" fullinertia="{diag}"/>'

    body_xml, equalities, actuators = [], [], []
    for arm in topology.arms:
        open_tags = 0
        xml = [
            f'<body name="{arm.name}_base" pos="{vec(arm.base.position)}" '
            f'quat="{quat(arm.base.rpy)}">'
        ]
        for link in arm.links:
            xml.append(
                f'<body name="{link.name}" pos="{vec(link.offset)}" quat="{quat(link.rpy)}">'
            )
            xml.append(inertial(link.mass, link.com, link.inertia))
            if link.joint.kind == "revolute":
                j = link.joint
                spring = (f'stiffness="{evaluate_float(j.stiffness[0], env):.9g}" '
                          f'springref="{evaluate_float(j.rest[0], env):.9g}" '
                          f'damping="{evaluate_float(j.damping[0], env):.9g}"')  # fmt: skip
                xml.append(f'<joint name="{j.name}" type="hinge" axis="{vec(j.axis)}" {spring}/>')
                if link.joint.actuated:
                    actuators.append(f'<motor joint="{link.joint.name}"/>')
            open_tags += 1
        xml.append(
            f'<site name="{arm.name}_tip" pos="{vec(arm.tip.position)}" '
            f'quat="{quat(arm.tip.rpy)}"/>'
        )
        xml.extend(["</body>"] * (open_tags + 1))
        body_xml.append("\n".join(xml))
    for load in topology.loads:
        first = load.grasps[0].arm
        last = next(a for a in topology.arms if a.name == first).links[-1].name
        body_xml.append(f"<!-- load {load.name} welded to {last} -->")
        for grasp in load.grasps[1:]:
            holder = next(a for a in topology.arms if a.name == grasp.arm).links[-1].name
            equalities.append(f'<weld body1="{holder}" body2="{load.name}" {WELD_SOFTNESS}/>')
        # the load's inertia rides on the first grasp's last link (as in soagen's tree)
        body_xml[-1] = ""
        idx = next(i for i, a in enumerate(topology.arms) if a.name == first)
        # the load frame in the last link's frame: tip placement after the inverse grasp
        arm = next(a for a in topology.arms if a.name == first)
        R_tip, p_tip = (
            rotation(arm.tip.rpy),
            np.array([evaluate_float(v, env) for v in arm.tip.position]),
        )
        R_lt = rotation(load.grasps[0].rpy)
        p_lt = np.array([evaluate_float(v, env) for v in load.grasps[0].position])
        R_load = R_tip @ R_lt.T
        pos = " ".join(f"{v:.9g}" for v in p_tip - R_load @ p_lt)
        extra = (f'<body name="{load.name}" pos="{pos}" quat="{matrix_quat(R_load)}">'
                 f"{inertial(load.mass, load.com, load.inertia)}</body>")  # fmt: skip
        body_xml[idx] = body_xml[idx].replace(
            f'<site name="{first}_tip"', extra + f'<site name="{first}_tip"', 1
        )
    return (
        '<mujoco><option timestep="0.001" integrator="RK4"/><worldbody>'
        + "\n".join(body_xml)
        + "</worldbody>"
        + (f"<equality>{''.join(equalities)}</equality>" if equalities else "")
        + (f"<actuator>{''.join(actuators)}</actuator>" if actuators else "")
        + "</mujoco>"
    )


def mujoco_call(topology: Topology, s: State) -> tuple[Callable[[], object], object] | None:
    """(mj_forward at state s, its MjData), or None (no MuJoCo or no equivalent model)."""
    try:
        import mujoco
    except ImportError:
        return None
    if topology.contact_names:
        return None  # rolling wheels need contacts with friction: a different model
    model = mujoco.MjModel.from_xml_string(mjcf(topology))
    data = mujoco.MjData(model)
    data.qpos[:] = s.q
    mujoco.mj_kinematics(model, data)
    for i in range(model.neq):  # weld the pose the consistent state has, not qpos0's
        b1, b2 = model.eq_obj1id[i], model.eq_obj2id[i]
        R1 = data.xmat[b1].reshape(3, 3)
        model.eq_data[i, 3:6] = R1.T @ (data.xpos[b2] - data.xpos[b1])
        q1_inv = np.zeros(4)
        mujoco.mju_negQuat(q1_inv, data.xquat[b1])
        mujoco.mju_mulQuat(model.eq_data[i, 6:10], q1_inv, data.xquat[b2])
    data.qvel[:] = s.qd
    data.ctrl[:] = s.tau[: model.nu]
    return (lambda: mujoco.mj_forward(model, data)), data


@dataclass
class SystemRun:
    """One system's figures from one run (times in ns; ``rows[0]`` is the reference)."""

    name: str
    joint_dof: int
    independent: int
    ops: int
    limit_ns: float
    generation_s: float
    generation_mib: float
    compile_s: dict[str, float]
    rows: list[tuple[str, float | None]]
    mujoco_error: float | None
    """|qacc_MuJoCo - qdd| / |qdd| at the benchmark state (None: no MuJoCo model)."""
    measured: str = ""
    """Set when this system was measured apart from the rest of the document's run
    (``run.py --systems``): that run's date and commit; its ratios are from that run."""

    def ns(self, part: str) -> float | None:
        """The median of the first row whose label contains ``part``."""
        return next(ns for label, ns in self.rows if part in label)


def run_system(
    name: str, tmp: Path, throughput: float, quick: bool, pin_exe: Path | None
) -> SystemRun:
    """Generate ``examples/<name>.yaml`` and time its fd against every peer."""
    topology_file = ROOT / "examples" / f"{name}.yaml"
    topology = load_topology(topology_file)
    folder = tmp / name
    generate(topology_file, folder)
    model = load_model(folder)
    fd, p = model.functions["fd"], model.parameter_defaults
    closed = ClosedChainNumeric(topology) if topology.loads else None
    s = benchmark_state(topology, closed)
    reps = 200 if quick else 2000
    rows: list[tuple[str, float | None]] = []
    at = [s.q, s.qd, s.tau, p]
    c_o2 = c_loop_ns(folder, model.info["name"], fd, ["-O2"], values=at)
    rows.append(("generated C, C loop, gcc -O2", c_o2))
    rows.append(
        (
            "generated C, C loop, gcc -O3 -march=native",
            c_loop_ns(folder, model.info["name"], fd, ["-O3", "-march=native"], values=at),
        )
    )
    lib = compile_fast_library(folder, folder / "libfast.so")
    fast = FastFunction(lib, fd)
    for buffer, value in zip(fast.inputs, (s.q, s.qd, s.tau, p), strict=True):
        buffer[: len(value)] = value
    rows.append(("generated C from Python (FastFunction.call)", python_ns(fast.call, 20 * reps)))
    n_batch = 10000
    states = np.tile(s.q, (n_batch, 1))
    batch_ns = python_ns(lambda: fast.batch(states, s.qd, s.tau, np.asarray(p)), 1, batches=5)
    rows.append(("generated C batched, per state (FastFunction.batch)", batch_ns / n_batch))
    external = ca.external(fd.name(), str(lib))
    rows.append(
        (
            "generated C via casadi.external, from Python",
            python_ns(lambda: external(s.q, s.qd, s.tau, p), reps),
        )
    )
    rows.append(
        (
            "CasADi virtual machine, single call (numpy in)",
            python_ns(lambda: fd(s.q, s.qd, s.tau, p), reps),
        )
    )
    mapped = fd.map(1000)
    Q, QD, TAU = (np.tile(v[:, None], (1, 1000)) for v in (s.q, s.qd, s.tau))
    rows.append(
        (
            "CasADi virtual machine, map(1000), per state",
            python_ns(lambda: mapped(Q, QD, TAU, p), 3) / 1000,
        )
    )
    if closed is not None:
        rows.append(
            (
                "soagen numerical solution (numpy KKT)",
                python_ns(lambda: closed.forward_dynamics(s.q, s.qd, s.tau), max(5, reps // 40)),
            )
        )
    else:
        tree = NumericModel(topology)
        rows.append(
            (
                "soagen numerical solution (numpy tree)",
                python_ns(lambda: tree.forward_dynamics(s.q, s.qd, s.tau), max(5, reps // 20)),
            )
        )
    pin_call = pinocchio_call(topology, s)
    label = (
        "Pinocchio pin.constraintDynamics, from Python"
        if topology.loads
        else "Pinocchio pin.aba, from Python"
    )
    rows.append((label, python_ns(pin_call, reps) if pin_call else None))
    cpp = pinocchio_cpp_ns(topology, s, pin_exe, tmp) if pin_exe else None
    rows.append((label.replace("pin.", "pinocchio::").replace("from Python", "C++ loop -O2"), cpp))
    mj, mj_error = mujoco_call(topology, s), None
    rows.append(
        (
            "MuJoCo mj_forward (MJCF; welds are soft), from Python",
            python_ns(mj[0], reps) if mj else None,
        )
    )
    if mj:  # how far its soft constraints leave it from the exact accelerations
        qdd = np.asarray(fd(s.q, s.qd, s.tau, p)).ravel()
        mj_error = float(np.linalg.norm(mj[1].qacc - qdd) / np.linalg.norm(qdd))
    if name == "two_wheeled_cart":
        from tests.peers import kane_cart

        kane_cart._derive.cache_clear()  # time the derivation itself
        t0 = time.perf_counter()
        kane_cart.forward(0.2, dict.fromkeys(kane_cart.STATE_NAMES, 0.1), (0.1, 0.2))
        derive_s = time.perf_counter() - t0
        state = dict.fromkeys(kane_cart.STATE_NAMES, 0.1)
        kane_ns = python_ns(lambda: kane_cart.forward(0.2, state, (0.1, 0.2)), reps)
        rows.append((f"sympy Kane, lambdified (derivation {derive_s:.1f} s), from Python", kane_ns))
    gen_s, gen_mib = generation_cost(topology_file, tmp / f"{name}_gen" / "gen")
    info = model.info
    compile_s = {
        flag: compile_object(folder, info["name"], flag)[1] for flag in ("-O1", "-O2", "-O3")
    }
    return SystemRun(
        name,
        len(topology.state_dofs),
        info["dof"]["independent"],
        operation_count(fd),
        operation_count(fd) / throughput * 1e9,
        gen_s,
        gen_mib,
        compile_s,
        rows,
        mj_error,
    )


def report(run: SystemRun) -> str:
    """One system's figures as text, every time also as a ratio to the C at -O2."""
    c_o2 = run.rows[0][1]
    assert c_o2 is not None
    lines = [
        f"{run.name}: {run.joint_dof} joint DOF ({run.independent} independent); fd {run.ops} "
        f"operations; op-count limit {run.limit_ns / 1000:.3f} us (C -O2 at "
        f"{c_o2 / run.limit_ns:.2f}x it)",
        f"  generation {run.generation_s:.2f} s, peak {run.generation_mib:.0f} MiB; model C "
        "compile " + ", ".join(f"{k} {v:.1f} s" for k, v in run.compile_s.items()),
        f"  MuJoCo's accelerations off the exact ones by {run.mujoco_error:.1e} (relative)"
        if run.mujoco_error is not None
        else "  no MuJoCo model",
        f"  {'implementation':62s} {'median':>12s} {'ratio to C -O2':>15s}",
    ]
    for label, ns in run.rows:
        ratio = "n/a" if ns is None else f"{ns / 1000:9.3f} us {ns / c_o2:14.2f}x"
        lines.append(f"  {label:62s} {ratio:>12s}")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--systems", nargs="+", default=list(SYSTEMS))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        throughput = scalar_throughput(Path(tmp))
        print(f"scalar throughput of this CPU: {throughput / 1e9:.2f} Gop/s "
              "(8 independent multiply-add chains, gcc -O2, not vectorised)")  # fmt: skip
        pin_exe = build_pinocchio_loop(Path(tmp))
        print("Pinocchio C++ loop: " + ("built" if pin_exe else "not built (compile failed)"))
        for name in args.systems:
            print("\n" + report(run_system(name, Path(tmp), throughput, args.quick, pin_exe)))


if __name__ == "__main__":
    main()

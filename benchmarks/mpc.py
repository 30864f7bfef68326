"""Today's IPOPT MPC of the cart against the SQP-RTI controller, in one run (issue 17).

    python3 benchmarks/mpc.py [--duration 5] [--platform] [--box]   # 15-40 min on 2 cores

1. Generates the cart with the MPC stage functions (``soagen generate
   examples/two_wheeled_cart.yaml --out out/mpc/two_wheeled_cart --mpc-step 0.1``) unless
   that folder is there, and times gcc on the stage functions alone (``step_jac`` and the
   ``ode_jac`` it calls, one C file; the example's flags, -O1, and -O2) and on the whole
   model library the example loads.
2. Runs examples/mpc_two_wheeled_cart.py (Opti + IPOPT on generated/two_wheeled_cart) and
   examples/mpc_rti_two_wheeled_cart.py for the same closed-loop time, one after the
   other in this process: time per sample (median, max), final errors, their ratio.
3. ``--platform``, ``--box`` (``--no-cart``: only these): the closed chains of
   examples/mpc_rti_three_leg_platform.py and examples/mpc_rti_two_arms_box.py: compile
   times, time per sample, tracking errors.

Writes out/mpc/benchmark.json (``--json``) and prints the rows of docs/mpc.md's table, with the
machine's load (``os.getloadavg``) before and after, since other jobs disturb timings.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples"))
import mpc_rti_three_leg_platform as platform_rti  # noqa: E402
import mpc_rti_two_arms_box as box_rti  # noqa: E402
import mpc_rti_two_wheeled_cart as cart_rti  # noqa: E402
import mpc_two_wheeled_cart as cart_ipopt  # noqa: E402
from mpc_rti_core import COMPILE_FLAGS  # noqa: E402

OUT = ROOT / "out" / "mpc"
CART_STEP, PLATFORM_STEP, BOX_STEP = 0.1, 0.05, 0.05  # s: the controllers' stage steps
O2_FLAGS = tuple("-O2" if f == "-O1" else f for f in COMPILE_FLAGS)


def generate(topology: str, folder: Path, step: float) -> float:
    """``soagen generate ... --mpc-step step`` into ``folder``, replaced; seconds.

    Always generated anew: a folder left by an earlier generator must not be measured.
    """
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "soagen.cli", "generate",
                    str(ROOT / "examples" / topology), "--out", str(folder), "--mpc-step",
                    str(step), "--quiet", "--force"], check=True)  # fmt: skip
    return time.perf_counter() - start


def stage_compile_seconds(folder: Path, flags: tuple[str, ...] = COMPILE_FLAGS) -> dict[str, float]:
    """Seconds of gcc (``flags``) on step_jac and the ode_jac it calls alone."""
    info = json.loads((folder / "model.json").read_text(encoding="utf-8"))
    step_jac = ca.Function.load(str(folder / info["functions"]["step_jac"]["file"]))
    ode_jac = ca.Function.load(str(folder / info["functions"]["ode_jac"]["file"]))
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("stages.c")
        cg.add(step_jac)
        cg.generate(tmp + os.sep)
        c_bytes = os.path.getsize(f"{tmp}/stages.c")
        start = time.perf_counter()
        before = os.times()
        subprocess.run(["gcc", *flags, f"{tmp}/stages.c", "-o", f"{tmp}/stages.so"],
                       check=True)  # fmt: skip
        after = os.times()
    return {
        "wall_s": time.perf_counter() - start,
        "cpu_s": (after.children_user - before.children_user)
        + (after.children_system - before.children_system),
        "flags": " ".join(flags),
        "c_bytes": c_bytes,
        "ode_jac_instructions": sum(
            int(f.n_instructions())
            for f in [ode_jac, *ode_jac.find_functions(-1)]
            if f.is_a("SXFunction")
        ),
    }


def library_compile_seconds(folder: Path) -> float:
    """The example's own compile of the whole model library (removed first): seconds."""
    name = json.loads((folder / "model.json").read_text(encoding="utf-8"))["name"]
    (folder / f"lib{name}.so").unlink(missing_ok=True)
    return cart_rti.ModelFolder(folder).compile_s


def figures(solve_s: np.ndarray) -> dict[str, float]:
    """Median and largest time per sample (ms) and the number of samples."""
    return {"median_ms": float(np.median(solve_s) * 1e3), "max_ms": float(np.max(solve_s) * 1e3),
            "samples": int(solve_s.size)}  # fmt: skip


def cart_errors(log: dict[str, np.ndarray]) -> dict[str, float]:
    return {
        "x_cm": float(abs(log["x"][-1] - cart_ipopt.TARGET_X) * 100),
        "heading_rad": float(abs(log["heading"][-1] - cart_ipopt.TARGET_HEADING)),
        "pitch_rad": float(abs(log["pitch"][-1])),
    }


def box_figures() -> dict[str, object]:
    """The two-arm box: generate, compile times, 4 s of closed loop (examples' settings)."""
    folder = OUT / "two_arms_box_mpc"
    out: dict[str, object] = {"generate_s": generate("two_arms_box_mpc.yaml", folder, BOX_STEP)}
    out["stage_compile"] = stage_compile_seconds(folder)
    out["stage_compile_O2"] = stage_compile_seconds(folder, O2_FLAGS)
    log, controller, model = box_rti.run(folder, 4.0)
    worst, tilt, final = box_rti.tracking_errors(log)
    cpu = np.array(controller.stats.cpu_s)
    out.update({**figures(log["solve_s"]), "cpu_median_ms": float(np.median(cpu) * 1e3),
                "cpu_max_ms": float(np.max(cpu) * 1e3), "worst_mm": worst * 1e3,
                "tilt_rad": tilt, "final_mm": final * 1e3,
                "closure_end": float(log["closure"][-1]),
                "bound_violation": float(np.max(controller.stats.bound_violation)),
                "qp_failures": controller.stats.qp_failures,
                "qp_iterations_median": float(np.median(controller.stats.qp_iterations)),
                "library_compile_s": model.compile_s})  # fmt: skip
    return out


def cart_figures(duration: float, compile_times: bool = True) -> dict[str, object]:
    """The cart: compile times, today's IPOPT example and the RTI controller, their ratio."""
    result: dict[str, object] = {}
    cart = OUT / "two_wheeled_cart"
    result["generate_s"] = generate("two_wheeled_cart.yaml", cart, CART_STEP)
    if compile_times:
        result["stage_compile"] = stage_compile_seconds(cart)
        result["stage_compile_O2"] = stage_compile_seconds(cart, O2_FLAGS)
        result["library_compile_s"] = library_compile_seconds(cart)
        print(f"stage functions: gcc {result['stage_compile']}, {result['stage_compile_O2']}; "
              f"whole library {result['library_compile_s']:.1f} s", flush=True)  # fmt: skip
    ipopt = cart_ipopt.run(ROOT / "generated" / "two_wheeled_cart", duration)
    i = result["ipopt"] = {**figures(ipopt["solve_s"]), **cart_errors(ipopt)}
    print("IPOPT", i, flush=True)
    rti, controller, _ = cart_rti.run(cart, duration)
    stats = controller.stats
    cpu = np.array(stats.cpu_s)
    r = result["rti"] = {**figures(rti["solve_s"]), **cart_errors(rti),
                         "cpu_median_ms": float(np.median(cpu) * 1e3),
                         "cpu_max_ms": float(np.max(cpu) * 1e3),
                         "cold_start_ms": float(rti["cold_start_s"]) * 1e3,
                         "qp_iterations_median": float(np.median(stats.qp_iterations)),
                         "qp_failures": stats.qp_failures,
                         "bound_violation": float(np.max(stats.bound_violation))}  # fmt: skip
    print("RTI", r, flush=True)
    result["ratio_median"] = i["median_ms"] / r["median_ms"]
    result["ratio_max"] = i["max_ms"] / r["max_ms"]
    print("\n| controller | median (ms) | max (ms) | x error (cm) | heading (rad) | pitch (rad) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label, f in (("IPOPT (today)", i), ("SQP-RTI + HPIPM", r)):
        print(f"| {label} | {f['median_ms']:.2f} | {f['max_ms']:.2f} | {f['x_cm']:.4f} | "
              f"{f['heading_rad']:.1e} | {f['pitch_rad']:.1e} |")  # fmt: skip
    print(f"\nratio IPOPT / RTI: median {result['ratio_median']:.0f}x, max "
          f"{result['ratio_max']:.0f}x", flush=True)  # fmt: skip
    return result


def platform_figures() -> dict[str, object]:
    """The 3-RPS platform: generate, compile times, 4 s of closed loop."""
    folder = OUT / "three_leg_platform"
    out: dict[str, object] = {"generate_s": generate("three_leg_platform.yaml", folder,
                                                     PLATFORM_STEP)}  # fmt: skip
    out["stage_compile"] = stage_compile_seconds(folder)
    out["stage_compile_O2"] = stage_compile_seconds(folder, O2_FLAGS)
    log, controller, model = platform_rti.run(folder, 4.0)
    height, roll = platform_rti.tracking_errors(log)
    cpu = np.array(controller.stats.cpu_s)
    out.update({**figures(log["solve_s"]), "cpu_median_ms": float(np.median(cpu) * 1e3),
                "cpu_max_ms": float(np.max(cpu) * 1e3), "height_mm": height * 1e3,
                "roll_rad": roll,
                "bound_violation": float(np.max(controller.stats.bound_violation)),
                "qp_failures": controller.stats.qp_failures,
                "library_compile_s": model.compile_s})  # fmt: skip
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="closed-loop time (s)")
    parser.add_argument("--platform", action="store_true", help="also the 3-RPS platform")
    parser.add_argument("--box", action="store_true", help="also the two-arm box")
    parser.add_argument("--no-cart", action="store_true", help="only the closed chains asked for")
    parser.add_argument("--json", default="benchmark.json", help="file name in out/mpc")
    parser.add_argument("--no-compile-times", action="store_true",
                        help="the cart without timing gcc (its library built already)")  # fmt: skip
    args = parser.parse_args()
    result: dict[str, object] = {"load_before": os.getloadavg(), "duration_s": args.duration}
    if not args.no_cart:
        result.update(cart_figures(args.duration, not args.no_compile_times))
    if args.platform:
        result["platform"] = platform_figures()
        print("platform", result["platform"], flush=True)
    if args.box:
        result["box"] = box_figures()
        print("box", result["box"], flush=True)
    result["load_after"] = os.getloadavg()
    print(f"load {result['load_before']} -> {result['load_after']}")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / args.json).write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()

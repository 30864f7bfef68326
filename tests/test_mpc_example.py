"""examples/mpc_two_wheeled_cart.py, short: it runs on the exported files without soagen.

The full 5 s run (docs/two_wheeled_cart.md) ends 0.004 cm from x = 1 m, 1e-5 rad from
heading 0.5 rad and 6e-4 rad from upright; here 0.6 s of closed loop (30 IPOPT solves).
"""

from __future__ import annotations

import json
import subprocess
import sys

from tests.conftest import EXAMPLES, GENERATED

SCRIPT = f"""
import json, sys
sys.path.insert(0, {str(EXAMPLES)!r})
import mpc_two_wheeled_cart as mpc
from pathlib import Path
log = mpc.run(Path({str(GENERATED / "two_wheeled_cart")!r}), 0.6)
assert "soagen" not in sys.modules, "the MPC example imported soagen"
print(json.dumps({{k: v.tolist() for k, v in log.items()}}))
"""


def test_mpc_example_balances_the_cart_without_soagen() -> None:
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          check=True, timeout=300)  # fmt: skip
    log = json.loads(done.stdout.strip().splitlines()[-1])
    assert len(log["solve_s"]) == 30  # every solve converged (IPOPT failure raises)
    assert max(abs(v) for v in log["tau1"] + log["tau2"]) <= 4.0 + 1e-6  # input bounds
    # starting 0.2 rad forward, the cart first backs off (non-minimum phase), the pitch
    # peaks near 0.5 rad at 0.3 s and is being brought back by 0.6 s
    assert max(log["pitch"]) < 0.6 and log["pitch"][-1] < max(log["pitch"]) - 0.1
    assert log["heading"][-1] > 0.01  # turning towards 0.5 rad

# For mypy only (pyproject.toml: mypy_path). CasADi's own stubs type SX, MX and DM as
# unrelated classes, but soagen builds one expression graph from both (MX calls of SX
# functions, SX Jacobians inside MX wrappers) and every such line trips them: here every
# name of casadi is Any, and mypy checks soagen's own types.
from typing import Any

def __getattr__(name: str) -> Any: ...

"""Split a large SX function into a chain of smaller ones, for the C compiler's sake.

gcc's register allocation grows faster than linearly with the size of one straight-line
function (one 78 000-operation function took 31 s at -O1 and 62 s at -O2 here), so the C
of a large model compiles slowly even though each operation is needed once. The remedy
does not change the arithmetic: the function's instruction list is cut into consecutive pieces
of at most ``max_instructions`` operations; each piece becomes an SX function of the values
it uses from the inputs and from earlier pieces, and returns the values later pieces or the
outputs use. An MX function of the original name, inputs and outputs calls the pieces in
order, so the code generator emits one C function per piece.

Constants are re-created in every piece that uses them instead of being passed along.
The values crossing a cut are stored and read back (each read behind CasADi's null test
of its input), which costs call time: at that size the pieces of 12 000 compiled in 19 s
at -O1 and 32 s at -O2, and the call took 1.3-1.5x as long (docs/benchmarks.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

MAX_PIECE_INSTRUCTIONS = 12000
"""The piece size the benchmarks use (``soagen generate --split-above``)."""


@dataclass
class _Piece:
    """One piece: its instructions and the values it passes on to later pieces."""

    instructions: list[int] = field(default_factory=list)
    passes: list[int] = field(default_factory=list)


@dataclass
class _Program:
    """An SX function's algorithm as values: value v is produced by instruction v."""

    op: list[int]
    deps: list[list[int]]
    """Values each instruction reads (instruction indices of their producers)."""
    inputs: dict[int, tuple[int, int]]
    """Input value -> (input index, nonzero)."""
    outputs: list[tuple[int, int, int]]
    """(output index, nonzero, value) of every output instruction."""


def _program(f: ca.Function) -> _Program:
    """Resolve ``f``'s work-vector slots into the values that occupy them at each step."""
    nodes = f.instructions_sx()
    slot: dict[int, int] = {}
    program = _Program([], [], {}, [])
    for k in range(f.n_instructions()):
        op, args, res = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        program.op.append(op)
        if op == ca.OP_OUTPUT:
            program.deps.append([slot[args[0]]])
            program.outputs.append((res[0], res[1], slot[args[0]]))
            continue
        if op == ca.OP_INPUT:
            program.deps.append([])
            program.inputs[k] = (args[0], args[1])
        else:
            program.deps.append([slot[w] for w in args[: nodes[k].n_dep()]])
        slot[res[0]] = k
    return program


def _pieces(program: _Program, max_instructions: int) -> list[_Piece]:
    """Consecutive operations in equal pieces, each with the values later pieces read.

    The last piece writes the outputs, so every output value made earlier is passed on.
    """
    work = [
        k for k, op in enumerate(program.op) if op not in (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST)
    ]
    count = -(-len(work) // max_instructions)
    size = -(-len(work) // count)
    return _passes(program, [_Piece(work[i : i + size]) for i in range(0, len(work), size)])


def _passes(program: _Program, pieces: list[_Piece]) -> list[_Piece]:
    """Fill in each piece's passed values: those later pieces read or the last one outputs."""
    owner = {k: i for i, piece in enumerate(pieces) for k in piece.instructions}
    last = len(pieces) - 1
    later: set[int] = set()
    for i, piece in enumerate(pieces):
        later |= {v for k in piece.instructions for v in program.deps[k] if owner.get(v, i) < i}
    later |= {v for _, _, v in program.outputs if owner.get(v, last) < last}
    for v in sorted(later):
        pieces[owner[v]].passes.append(v)
    return pieces


def _piece_function(f: ca.Function, program: _Program, pieces: list[_Piece], i: int) -> ca.Function:
    """Piece i as an SX function of f's inputs and the earlier pieces' passed values.

    It returns its own passed values, or, for the last piece, f's outputs.
    """
    inputs = [ca.SX.sym(f.name_in(j), f.sparsity_in(j)) for j in range(f.n_in())]
    earlier = [ca.SX.sym(f"w{j}", len(pieces[j].passes)) for j in range(i)]
    value: dict[int, ca.SX] = {v: inputs[j].nz[nz] for v, (j, nz) in program.inputs.items()}
    for j in range(i):
        value.update({v: earlier[j][r] for r, v in enumerate(pieces[j].passes)})

    def operand(v: int) -> ca.SX:
        if program.op[v] == ca.OP_CONST:
            return ca.SX(f.instruction_constant(v))
        return value[v]

    for k in pieces[i].instructions:
        args = [operand(v) for v in program.deps[k]]
        op = program.op[k]
        value[k] = ca.SX.unary(op, args[0]) if len(args) == 1 else ca.SX.binary(op, *args)
    names = [*f.name_in(), *(f"w{j}" for j in range(i))]
    if i < len(pieces) - 1:
        passed = ca.vertcat(*(value[v] for v in pieces[i].passes))
        return ca.Function(f"{f.name()}_piece{i}", [*inputs, *earlier], [passed], names, [f"w{i}"])
    outputs = [ca.SX(f.sparsity_out(j)) for j in range(f.n_out())]
    for j, nz, v in program.outputs:
        outputs[j].nz[nz] = operand(v)
    return ca.Function(f"{f.name()}_piece{i}", [*inputs, *earlier], outputs, names, f.name_out())


def split_function(f: ca.Function, max_instructions: int = MAX_PIECE_INSTRUCTIONS) -> ca.Function:
    """``f`` as an MX chain of SX pieces of at most ``max_instructions`` operations each.

    Same name, inputs, outputs and values (operation for operation); ``f`` itself if it is
    small enough, not an SX function, or uses an operation the replay does not know
    (a call of another function).
    """
    if max_instructions < 1:
        raise ValueError(f"pieces need at least one operation, not {max_instructions}")
    if not f.is_a("SXFunction") or f.n_instructions() <= max_instructions:
        return f
    program = _program(f)
    if any(len(d) > 2 for d in program.deps):
        return f
    pieces = _pieces(program, max_instructions)
    if len(pieces) < 2:  # over the limit only by its input, output and constant instructions
        return f
    inputs = [ca.MX.sym(f.name_in(j), f.sparsity_in(j)) for j in range(f.n_in())]
    passed: list[ca.MX] = []
    for i in range(len(pieces)):
        out = _piece_function(f, program, pieces, i).call([*inputs, *passed])
        passed.append(out[0])
    return ca.Function(f.name(), inputs, out, f.name_in(), f.name_out())


def separate_input(f: ca.Function, seed: int) -> tuple[ca.Function, ca.Function]:
    """``f`` cut into the work that does not depend on input ``seed`` and the work that does.

    Returns (head, tail): ``head(*inputs) -> tape``, the values the tail reads; and
    ``tail(*inputs, tape) -> f's outputs``. ``tail(*inputs, head(*inputs))`` equals ``f``
    operation for operation; a caller that evaluates ``f`` at one point for several values
    of input ``seed`` (e.g. the seeds of reverse sweeps) runs the head once and the tail
    once per value. ``head`` ignores input ``seed``.
    """
    if not f.is_a("SXFunction"):
        raise ValueError(f"{f.name()}: only an SX function can be cut, not {f.class_name()}")
    program = _program(f)
    if any(len(d) > 2 for d in program.deps):
        raise ValueError(f"{f.name()}: calls another function; expand it first")
    depends: set[int] = {v for v, (j, _) in program.inputs.items() if j == seed}
    work = [k for k, op in enumerate(program.op) if op not in (ca.OP_OUTPUT, ca.OP_CONST)]
    for k in work:
        if any(v in depends for v in program.deps[k]):
            depends.add(k)
    work = [k for k in work if program.op[k] != ca.OP_INPUT]
    head = _Piece([k for k in work if k not in depends])
    tail = _Piece([k for k in work if k in depends])
    pieces = _passes(program, [head, tail])
    head_f = _renamed(_piece_function(f, program, pieces, 0), f"{f.name()}_head", ["tape"])
    tail_f = _renamed(_piece_function(f, program, pieces, 1), f"{f.name()}_tail", f.name_out())
    return head_f, tail_f


def _renamed(f: ca.Function, name: str, outputs: list[str]) -> ca.Function:
    """The SX function ``f`` as ``name``, its last input ``w0`` (if any) called ``tape``."""
    args = f.sx_in()
    names = [n if n != "w0" else "tape" for n in f.name_in()]
    return ca.Function(name, args, f.call(args), names, outputs)

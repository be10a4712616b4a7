"""The two ways of compiling the loops (numba IR inlining or LLVM's own) give the same bits, and
numba's inliner copying a callee once (``pendubot._jit``) builds the code numba's own does.

The suite runs with ``PENDUBOT_INLINE=never`` (conftest.py); users get ``always``.  The first
test digests TS runs through every compiled path in this process and in a process on the other
mode.
"""

from __future__ import annotations

import inspect
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
from numba import njit
from numba.core import inline_closurecall as icc

import pendubot._jit as jit
from jit_digests import digests

HERE = Path(__file__).parent


def test_inlined_and_called_kernels_give_the_same_bits():
    other = "always" if jit.INLINE == "never" else "never"
    env = {**os.environ, "PENDUBOT_INLINE": other,
           "PYTHONPATH": os.pathsep.join([str(HERE.parent / "src"), str(HERE)])}
    proc = subprocess.run([sys.executable, str(HERE / "jit_digests.py")], env=env,
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-2000:]
    theirs = json.loads(proc.stdout.strip().splitlines()[-1])
    mine = digests()
    assert set(mine) == {"ideal", "imperfections", "rk4", "lockstep batch"}
    assert theirs == mine


# -- numba's inliner, copying a callee once (pendubot._jit._copy_callees_once) ------------------

@njit(inline="always")
def _branchy(a, i):
    if a[i] > 0.0:
        return a[i]
    return -0.5 * a[i]


@njit(inline="always")
def _looping(a, n):
    s = 0.0
    for i in range(n):
        if i % 3 == 0:
            s += _branchy(a, i)
        else:
            s -= 0.25 * _branchy(a, i)
    return s


def _caller(a, n):
    return _looping(a, n) + _looping(a[::-1].copy(), n - 1)


def test_numbas_inliner_copies_a_callee_once_on_this_numba():
    assert jit.INLINER_COPIES_ONCE
    method = icc.InlineWorker.inline_ir
    assert method._pendubot_copies_once
    assert "copy.deepcopy(the_ir.blocks[block_label])" in inspect.getsource(
        method._pendubot_original)


def test_the_inliner_copying_once_builds_numbas_machine_code():
    patched = icc.InlineWorker.inline_ir
    a = np.linspace(-1.0, 1.0, 7)

    def build(method):
        icc.InlineWorker.inline_ir = method
        try:
            f = njit(_caller)  # a dispatcher of its own, compiled here
            return f(a, 7), f.inspect_asm(f.signatures[0])
        finally:
            icc.InlineWorker.inline_ir = patched

    value, code = build(patched)
    value_numba, code_numba = build(patched._pendubot_original)
    assert value == value_numba
    # the same instructions; labels and symbols carry numba's global counters
    assert re.sub(r"\d+", "N", code) == re.sub(r"\d+", "N", code_numba)


def test_the_loops_step_kernels_are_inlined_by_llvm_and_the_called_kernels_stay_calls():
    # inlined_kernel: compiled once by numba, alwaysinline in LLVM, so the loop's optimised IR
    # calls none of them; the RK4 step, a called_kernel compiled while the plant's step is,
    # must not take on that forceinline and stays a call
    import pendubot as pb
    from pendubot.control.user import NumbaLaw
    from pendubot.simulation import kernel as K
    from pendubot.simulation.loops import loops_for

    @njit
    def law(theta, t, x, trig, w, z, h):  # a closure: its loop is compiled here, not cached
        return -x[0]

    pb.simulate(pb.Pendubot(), NumbaLaw(law), duration=0.001)
    ll = next(iter(loops_for(law).advance.inspect_llvm().values()))
    body = re.search(r"define [^\n]*advance[^\n]*\{(.*?)\n\}", ll, re.S).group(1)
    called = set(re.findall(r"call [^@]*@([\w.$]+)", body))

    def mangled(fn):
        name = fn.py_func.__name__
        return f"6kernel{len(name)}{name}B"

    for fn in (K._step, K._disturbance, K._advance_exosystem, K._accumulate_in_loop):
        assert fn.targetoptions["forceinline"] is True
        assert not [c for c in called if mangled(fn) in c], fn.py_func.__name__
    assert [c for c in called if mangled(K._rk4_step) in c]

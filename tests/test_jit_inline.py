"""The two ways of compiling the loops (numba IR inlining or LLVM's own) give the same bits.

The suite runs with ``PENDUBOT_INLINE=never`` (conftest.py); users get ``always``.  This test
digests TS runs through every compiled path in this process and in a process on the other mode.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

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

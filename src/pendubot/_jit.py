"""The one numba decorator every compiled kernel uses, and where its machine code is cached.

The cache directory is named after a hash of the modules of ``model``, ``control`` and
``simulation`` that hold compiled code (:func:`_compiles`; under ``$NUMBA_CACHE_DIR`` or
``~/.cache/pendubot/numba``) and of :data:`INLINE`, so an edit there compiles afresh and an edit
elsewhere keeps the cache.  Numba's inliner is made to copy a callee's IR once
(:func:`_copy_callees_once`).  Why these options and this cache: ``docs/design/infrastructure.md``.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path

from llvmlite import ir
from numba import config, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["kernel", "body_kernel", "called_kernel", "inlined_kernel", "loop_kernel",
           "parallel_kernel", "borrowed",
           "float_bits", "bits_float", "CACHE_DIR", "INLINE"]


def _inline_mode() -> str:
    mode = os.environ.get("PENDUBOT_INLINE", "always").strip().lower() or "always"
    return mode if mode in ("always", "never") else "always"


#: How the equation kernels reach the loops that call them: ``"always"`` (the default) inlines
#: them in numba's IR, so the law and the plant become one function (the fastest machine code);
#: ``"never"`` leaves them to LLVM's own inlining, which builds much faster and runs slower
#: (measured: ``docs/design/infrastructure.md``), with the same bits.  Set
#: with ``$PENDUBOT_INLINE``; the test suite uses ``never``.
INLINE = _inline_mode()


#: Sub-packages whose sources can reach compiled code (kernels, and the constants they read at
#: compile time); an edit anywhere else (cli, report, plots, analysis) keeps the cache.
_COMPILED_PACKAGES = ("model", "control", "simulation")


_COMPILED = re.compile(
    r"^\s*@(kernel|body_kernel|called_kernel|loop_kernel|parallel_kernel|njit|numba\.njit"
    r"|intrinsic)\b"
    r"|njit\(", re.M)


def _compiles(path: Path) -> bool:
    """Whether the module at ``path`` holds compiled code (it uses this module's decorators or
    numba): only those can change machine code.  A module whose constants a kernel reads holds
    kernels itself (the ``IMP_*`` slots of ``simulation/imperfections.py``, say)."""
    text = path.read_text(encoding="utf-8")
    return bool(_COMPILED.search(text))


def _cache_dir() -> str:
    pkg = Path(__file__).resolve().parent
    h = hashlib.sha256()
    sources = [pkg / "_jit.py"] + [p for d in _COMPILED_PACKAGES for p in (pkg / d).rglob("*.py")
                                   if _compiles(p)]
    for path in sorted(sources):
        h.update(path.relative_to(pkg).as_posix().encode())
        h.update(path.read_bytes())
    h.update(f"inline={INLINE}".encode())
    base = config.CACHE_DIR or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "pendubot", "numba")
    path = os.path.join(base, h.hexdigest()[:16])
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        path = os.path.join(tempfile.gettempdir(), "pendubot-numba", h.hexdigest()[:16])
        os.makedirs(path, exist_ok=True)
    return path


CACHE_DIR = _cache_dir()
config.CACHE_DIR = CACHE_DIR

#: The lines of numba 0.68's ``InlineWorker.inline_ir`` that :func:`_copy_callees_once`
#: replaces, and their replacements: the callee's IR copied block by block becomes one deep
#: copy of its blocks; the copy of that copy kept to be returned becomes the IR passed in
#: (which the method never mutates).
_INLINER_EDITS = (
    ("""\
        kernel_copy.blocks = {}
        for block_label, block in the_ir.blocks.items():
            new_block = copy.deepcopy(the_ir.blocks[block_label])
            kernel_copy.blocks[block_label] = new_block
""", """\
        kernel_copy.blocks = copy.deepcopy(the_ir.blocks)
"""),
    ("""\
    callee_ir = copy_ir(callee_ir)
""", """\
    callee_ir_passed = callee_ir
    callee_ir = copy_ir(callee_ir)
"""),
    ("""\
    callee_ir_original = copy_ir(callee_ir)
""", """\
    callee_ir_original = callee_ir_passed
"""),
)


def _copy_callees_once() -> bool:
    """Make numba's inliner copy a callee's IR once, in one deep copy.

    Before it inlines a function (``inline="always"``), numba's ``InlineWorker.inline_ir``
    deep-copies the callee's IR, each block on its own, and then copies that copy again, to
    return an unmutated IR that its callers discard.  The blocks share one scope, which
    holds every variable of the function, so each block's copy copies the whole scope again:
    the cost grows as blocks times variables, and a law inlined into a closed loop (its own
    callees inlined first) costs seconds to copy (numba issue #8989; numba-cuda PR #689,
    not merged, proposes the same two changes).  Here the blocks are copied in one
    ``copy.deepcopy``, the scope once and shared by the copied blocks as by the originals, and
    the IR returned is the one passed in, which the method reads but never mutates (it works
    on the copy).  The inliner then renames the copy's variables as before: the same IR, the
    same machine code (``tests/test_jit_inline.py``).  Applied only where numba's source holds
    each of :data:`_INLINER_EDITS` once, as written; else numba is left as it is.  What it
    saves: ``docs/design/infrastructure.md``.

    Returns
    -------
    bool
        Whether the inliner now copies once.
    """
    import inspect
    import textwrap

    from numba.core import inline_closurecall as icc

    method = icc.InlineWorker.inline_ir
    if getattr(method, "_pendubot_copies_once", False):
        return True
    try:
        source = textwrap.dedent(inspect.getsource(method))
    except (OSError, TypeError):
        return False
    if any(source.count(old) != 1 for old, _ in _INLINER_EDITS):
        return False
    for old, new in _INLINER_EDITS:
        source = source.replace(old, new)
    namespace: dict = {}
    exec(compile(source, f"{icc.__file__} (inline_ir, copying once: pendubot._jit)", "exec"),
         icc.__dict__, namespace)
    patched = namespace["inline_ir"]
    patched.__doc__ = method.__doc__
    patched._pendubot_copies_once = True
    patched._pendubot_original = method  # numba's own, for the tests to compare with
    icc.InlineWorker.inline_ir = patched
    return True


#: Whether numba's inliner copies a callee once (:func:`_copy_callees_once`).
INLINER_COPIES_ONCE = _copy_callees_once()

#: The options every decorator here shares.  ``forceinline=False`` for all but
#: :data:`inlined_kernel`: numba gives a function compiled for a caller the caller's
#: ``forceinline`` unless its own is set, and a callee's machine code must not depend on which
#: caller compiled it first.
_OPTIONS = {"cache": True, "error_model": "numpy", "forceinline": False}

kernel = njit(**_OPTIONS, inline=INLINE)

def body_kernel(fn):
    """The marker of a loop body: a plain Python function whose source each law's generated
    module compiles with the law a global there (:mod:`pendubot.simulation.loops`), so that
    the law is a direct call, inlined, and the loop is cached (a function passed as a value is
    a first-class function, which numba does not cache).  Never compiled by itself."""
    return fn


#: The decorator of a large kernel that its callers call rather than inline (in numba's IR,
#: whatever :data:`INLINE` says): the RK4 step, the sensors and the actuator with their
#: imperfections (``simulation.kernel.sense``, ``actuate``; off the ideal loop's path), the
#: Coulomb friction's branch-free ``tanh`` (``model.kernels.smooth_sign``, the packs'
#: ``_friction_signs``: inlined, it tripled TS's single-loop compile), the sliding-mode
#: regulator's Francis steady state (off its default path) and the swing-up supervisor's laws
#: and mode switch.  Inlining copies the
#: callee's IR into every caller, block by block (numba issue #8989), and these are the
#: largest callees (their share of a loop's compile: ``docs/design/infrastructure.md``).
#: Each is compiled once and cached; a step that uses one pays a call.
called_kernel = njit(**_OPTIONS)

#: The decorator of a kernel on every step of the single-run loop that numba compiles once and
#: LLVM inlines into each caller (``forceinline``: the function is ``alwaysinline``): the plant's
#: step and the disturbance (``simulation.kernel._step``, ``_disturbance``), the exosystem's
#: update and the step sums in that loop.  Numba's passes then run once for it, not once in
#: every law's loop as for an inlined :data:`kernel`, and the step pays no call.
inlined_kernel = njit(**{**_OPTIONS, "forceinline": True})

#: The decorator of the closed loop itself (one call per run): the same options, but not
#: inlined into its callers, so that the batch loop compiles it as one ordinary function call.
loop_kernel = njit(**_OPTIONS)

#: The decorator of the loops over independent runs (``numba.prange``, threads without the
#: GIL); not inlined, as it is only ever called from Python.
parallel_kernel = njit(**_OPTIONS, parallel=True)


@intrinsic
def borrowed(typingctx, arr):
    """A view of the array ``arr`` (same type, shape, strides and data) without an owner.

    Numba counts references to an array through its ``meminfo`` pointer, with atomic
    operations (``lock``-prefixed on x86, some 20 cycles each); a view with a null ``meminfo``
    skips them (the runtime's ``NRT_incref`` and ``NRT_decref`` return at once on null).
    Every kernel inlined into a loop increments and decrements its array arguments at each
    call, and numba's reference-count pruning fails to remove these pairs where the callee
    branches (the law chosen at run time among all the laws, the exosystem update): the
    closed loop (:func:`pendubot.simulation.kernel.loop_body`) therefore works on
    borrowed views of its arrays (what it saves per step: ``make bench``).

    Only valid while something else keeps ``arr`` alive: use it on a function's array
    arguments (the caller holds them), within that function, and never return it or store
    it.  Writes through the view reach ``arr``.
    """
    sig = arr(arr)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, value=args[0])
        ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
        return ary._getvalue()

    return sig, codegen


@intrinsic
def float_bits(typingctx, x):
    """The IEEE 754 bits of the float64 ``x`` as an int64 (a bit cast, no conversion)."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def bits_float(typingctx, b):
    """The float64 whose IEEE 754 bits are the int64 ``b`` (inverse of :func:`float_bits`)."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen

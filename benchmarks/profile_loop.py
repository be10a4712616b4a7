"""Where a controller's single-run loop spends its time: a sampling profile of its machine code.

Run with ``.venv/bin/python benchmarks/profile_loop.py --controller exact`` (``--help`` for the
options).  Needs Linux ``perf`` (Debian's ``linux-perf``; software clock samples, so it works
in a VM without hardware counters) and ``objdump`` (binutils).

The loop of one law (:func:`pendubot.simulation.loops.loops_for`) is compiled (or loaded from
the cache), its machine code copied out of this process's memory and disassembled, and the
paper's 20 s run repeated while ``perf record -e cpu-clock`` samples this process.  Printed:
the share of the samples in the 256 KiB of code from the loop's start (the loop and what is
linked after it, such as the sines and cosines it calls), the share of each 256-byte stretch
of that code (the law's series, the sines and cosines, eq. (2)'s division, ...), and the
instructions with the most samples, each with the one before it (a sample usually lands on
the instruction after the one that waited).  Numba's JIT code has no symbols, so the
stretches are named by reading the instructions (``--dump`` writes the whole listing).
"""

from __future__ import annotations

import argparse
import bisect
import collections
import os
import shutil
import subprocess
import sys
import tempfile
import time

import pendubot as pb
from pendubot.control.registry import make_controller
from pendubot.simulation.loops import loops_for

CODE_BYTES = 256 * 1024  # read at most this much code from the function's start


def machine_code(advance) -> tuple[int, bytes]:
    """The address of the compiled loop and its code bytes (read through /proc/self/mem, which
    stops at the end of the mapping instead of faulting)."""
    cres = advance.overloads[advance.signatures[0]]
    addr = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    code = b""
    with open("/proc/self/mem", "rb") as mem:
        mem.seek(addr)
        while len(code) < CODE_BYTES:
            try:
                code += mem.read(4096)
            except OSError:
                break
    return addr, code


def disassemble(addr: int, code: bytes, tmp: str) -> list[tuple[int, str]]:
    """``(address, instruction)`` of ``code`` loaded at ``addr`` (objdump)."""
    path = os.path.join(tmp, "loop.bin")
    with open(path, "wb") as f:
        f.write(code)
    out = subprocess.run(["objdump", "-D", "-b", "binary", "-m", "i386:x86-64",
                          f"--adjust-vma={addr:#x}", path], capture_output=True, text=True,
                         check=True).stdout
    rows = []
    for line in out.splitlines():
        parts = line.split("\t")
        if len(parts) >= 3 and parts[0].strip().endswith(":"):
            rows.append((int(parts[0].strip()[:-1], 16), parts[2].strip()))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller", default="exact", help="a registered controller (default exact)")
    ap.add_argument("--seconds", type=float, default=6.0, help="sampling time (default 6)")
    ap.add_argument("--top", type=int, default=25, help="instructions to list (default 25)")
    ap.add_argument("--dump", metavar="FILE", help="write the annotated listing to FILE")
    opts = ap.parse_args()
    for tool in ("perf", "objdump"):
        if shutil.which(tool) is None:
            sys.exit(f"profile_loop: {tool} not found (Debian: apt-get install "
                     f"{'linux-perf' if tool == 'perf' else 'binutils'})")
    plant = pb.Pendubot()
    design = make_controller(opts.controller, plant)
    pb.simulate(plant, design, duration=0.001)  # compile (or load) the loop
    law, lane_law = design.law_functions()
    addr, code = machine_code(loops_for(law, lane_law).advance)
    n = 400_000
    with tempfile.TemporaryDirectory() as tmp:
        rows = disassemble(addr, code, tmp)
        data = os.path.join(tmp, "perf.data")
        rec = subprocess.Popen(["perf", "record", "-q", "-e", "cpu-clock", "-F", "10000",
                                "-p", str(os.getpid()), "-o", data],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(0.5)  # perf attaches
        t0, runs = time.perf_counter(), 0
        while time.perf_counter() - t0 < opts.seconds:
            pb.simulate(plant, design, duration=20.0, record_every=n)
            runs += 1
        wall = time.perf_counter() - t0
        rec.send_signal(2)
        rec.wait()
        ips = subprocess.run(["perf", "script", "-i", data, "-F", "ip"], capture_output=True,
                             text=True).stdout.split()
    hits = collections.Counter(int(ip, 16) for ip in ips)
    total = sum(hits.values())
    inside = {ip: c for ip, c in hits.items() if addr <= ip < addr + len(code)}
    n_in = sum(inside.values())
    print(f"{opts.controller}: {runs} runs of 20 s, {wall / (runs * n) * 1e9:.1f} ns per step "
          f"while sampled; {total} samples, {n_in / max(total, 1):.1%} in the loop's code "
          f"({len(code)} code bytes from {addr:#x})")
    if not n_in:
        return
    stretch = collections.Counter()
    for ip, c in inside.items():
        stretch[(ip - addr) // 256 * 256] += c
    print("share of the loop's samples by 256-byte stretch (>= 1 %):")
    for off in sorted(stretch):
        if stretch[off] >= 0.01 * n_in:
            print(f"  +{off:#07x}  {stretch[off] / n_in:6.1%}")
    starts = [a for a, _ in rows]
    text = dict(rows)
    print(f"the {opts.top} instructions with the most samples (offset, share, instruction | "
          "the one before):")
    for ip, c in sorted(inside.items(), key=lambda kv: -kv[1])[:opts.top]:
        i = bisect.bisect_left(starts, ip)
        before = text[starts[i - 1]] if i > 0 else "?"
        print(f"  +{ip - addr:#07x}  {c / n_in:6.1%}  {text.get(ip, '?')[:44]:44s} | {before[:44]}")
    if opts.dump:
        with open(opts.dump, "w") as f:
            for a, ins in rows:
                f.write(f"+{a - addr:#07x} {inside.get(a, 0) / n_in:6.2%} {ins}\n")
        print(f"listing: {opts.dump}")


if __name__ == "__main__":
    main()

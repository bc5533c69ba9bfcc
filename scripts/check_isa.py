#!/usr/bin/env python3
"""Checks that a binary runs no instruction beyond baseline x86-64 outside the code that is
only entered after the processor has been checked.

The rule (docs/design.md, "Instruction sets"): every function whose machine code uses an
instruction set beyond x86-64 baseline (SSE2) belongs to a per-target namespace,
`mpm::avx2::` for AVX2 + FMA (VEX-encoded instructions) or `mpm::avx512::` for AVX-512
(EVEX-encoded instructions). A function that merely names such a namespace in its
template arguments (tbb::...::start_for<mpm::avx2::...>) counts as belonging to it: only
code of that target can instantiate it. Static initializers, test registrations, sanitizer
constructors and library templates (std::, testing::, Eigen::, tbb::) have no target
namespace, so any AVX in them is reported; that is the class of bug that made the test
binary die with SIGILL at start-up on a processor without AVX-512.

    scripts/check_isa.py build/release/tests/mpm_tests build/release/bench/bench ...

Prints one line per offending function (the instruction set, the function's demangled
name and its first offending instruction) and exits 1 when there is any, 0 otherwise.
"""
import argparse
import re
import shutil
import subprocess
import sys

# Legacy prefixes that may stand before a VEX (c4, c5) or EVEX (62) escape byte. In 64-bit
# mode c4 and c5 are always VEX and 62 is always EVEX (LES, LDS and BOUND do not exist).
LEGACY_PREFIXES = {"26", "2e", "36", "3e", "64", "65", "67"}
# Non-VEX instructions of extensions past SSE2 that a compiler emits only when told the
# processor has them (tzcnt is left out: it decodes as bsf on older processors, and GCC
# emits it for baseline x86-64 on purpose).
BEYOND_SSE2 = re.compile(
    r"^(popcnt|lzcnt|crc32|movbe|pshufb|palignr|phadd|phsub|pmaddubsw|pmulhrsw|psign|pabs"
    r"|pmulld|pminsd|pmaxsd|pminud|pmaxud|pminsb|pmaxsb|pminuw|pmaxuw|ptest|pblend|blendp"
    r"|blendvp|insertps|extractps|pextrd|pextrq|pextrb|pinsrd|pinsrq|pinsrb|pmovzx|pmovsx"
    r"|roundp|rounds|dpp|mpsadbw|phminposuw|packusdw|pcmpeqq|pcmpgtq|movntdqa"
    r"|haddp|hsubp|addsubp|movddup|movshdup|movsldup|lddqu|pcmpestr|pcmpistr)")

LEVEL_NAMES = {1: "sse3+", 2: "avx (VEX)", 3: "avx512 (EVEX)"}
# The most a function in each namespace may use.
ALLOWED = [("mpm::avx512::", 3), ("mpm::avx2::", 2)]


def level_of(raw, mnemonic):
    i = 0
    while i < len(raw) and raw[i] in LEGACY_PREFIXES:
        i += 1
    if i < len(raw):
        if raw[i] == "62":
            return 3
        if raw[i] in ("c4", "c5"):
            return 2
    if BEYOND_SSE2.match(mnemonic):
        return 1
    return 0


def allowed_level(name):
    best = 0
    for prefix, lvl in ALLOWED:
        if prefix in name:
            best = max(best, lvl)
    return best


FUNC = re.compile(r"^[0-9a-f]+ <(.*)>:$")
INSN = re.compile(r"^\s*[0-9a-f]+:\t((?:[0-9a-f]{2} )+)\s*\t?(.*)$")


def scan(path):
    """Yields (name, level, instruction) for each function above its allowed level."""
    cmd = ["objdump", "-d", "-C", "--insn-width=15", path]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, errors="replace")
    name, worst, first, limit = None, 0, "", 0

    def flush():
        if name is not None and worst > limit:
            return (name, worst, first)
        return None

    for line in proc.stdout:
        m = FUNC.match(line)
        if m:
            hit = flush()
            if hit:
                yield hit
            name, worst, first = m.group(1), 0, ""
            limit = allowed_level(name)
            continue
        if name is None:
            continue
        m = INSN.match(line)
        if not m:
            continue
        raw = m.group(1).split()
        text = m.group(2).strip()
        lvl = level_of(raw, text.split(" ")[0] if text else "")
        if lvl > worst:
            worst = lvl
            if lvl > limit:
                first = text
    hit = flush()
    if hit:
        yield hit
    if proc.wait() != 0:
        raise SystemExit(f"check_isa: objdump failed on {path}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("binaries", nargs="+", help="executables or object files to check")
    ap.add_argument("--most", type=int, default=40, help="offenders to list per binary (default 40)")
    args = ap.parse_args()
    if not shutil.which("objdump"):
        sys.exit("check_isa: objdump not found (Debian package binutils)")
    bad_total = 0
    for path in args.binaries:
        try:
            hits = list(scan(path))
        except FileNotFoundError:
            sys.exit(f"check_isa: {path}: no such file")
        bad_total += len(hits)
        if not hits:
            print(f"check_isa: {path}: ok (no code beyond x86-64 baseline outside mpm::avx2/mpm::avx512)")
            continue
        print(f"check_isa: {path}: {len(hits)} function(s) outside a target namespace use instructions "
              "beyond x86-64 baseline:")
        hits.sort(key=lambda h: -h[1])  # the widest instruction sets first
        for name, lvl, insn in hits[: args.most]:
            print(f"  {LEVEL_NAMES[lvl]:14s} {name}    [{insn}]")
        if len(hits) > args.most:
            print(f"  ... and {len(hits) - args.most} more")
    sys.exit(1 if bad_total else 0)


if __name__ == "__main__":
    main()

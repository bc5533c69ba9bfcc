#!/usr/bin/env python3
"""The test binary and bench on processors this machine is not: QEMU's user-mode emulation
(Debian's qemu-user) of a Haswell (AVX2 + FMA, no AVX-512) and of bare x86-64 (qemu64: SSE2,
no AVX). On each, the programs must start (no instruction beyond what the processor has may
run before the processor is checked: docs/design.md §14), the tests that need a missing
instruction set must say they skip, the code the processor has must pass its checks, and
bench must refuse a variant the processor cannot run with exit 2 and a message naming the
instruction set, while timing the ones it can.

    tests/test_emulated_cpu.py --tests build/release/tests/mpm_tests --bench build/release/bench/bench

Exit 0 when everything passed, 1 on any failure, 77 (ctest's SKIP_RETURN_CODE) when
qemu-x86_64 is not installed. The emulation is slow (about 100-300x), so the test binary
runs a subset: the registry, the F8/D4/F16 lane checks, and the agreement with the double
reference of one variant per kind of code.
"""
import argparse
import csv
import os
import shutil
import subprocess
import sys
import tempfile

# (qemu CPU model, what it lacks, the variants it can run, one it cannot)
CPUS = [
    ("Haswell", "AVX-512", ["avx2-mls", "baseline-apic", "ref-mls"], "avx512-mls"),
    ("qemu64", "AVX2", ["ref-mls", "scalar-mls"], "avx2-mls"),
]
# The agreement tests (one variant per kind of code: blocked F8 run-batched, dense F8,
# Eigen baseline, D4 double, compiler vectorization, scalar, F16) and the lane checks.
AGREE = ["avx2_mls", "avx2_mls_dense", "baseline_apic", "avx2_mls_f64", "autovec_mls", "scalar_mls", "avx512_mls"]
FILTER = ":".join(["Registry.*", "HwFlops.*", "MaterialsAvx2.*", "MaterialsD4.NumberOps", "MaterialsAvx512.*",
                   "SvdAvx512.*"] + [f"AllVariants/Agreement.*/{v}" for v in AGREE])

failures = []


def check(ok, what):
    print(("ok    " if ok else "FAIL  ") + what, flush=True)
    if not ok:
        failures.append(what)


def run(qemu, cpu, argv, timeout=900):
    env = dict(os.environ)
    env.pop("MPM_LIKWID_FAKE_READING", None)
    p = subprocess.run([qemu, "-cpu", cpu] + argv, capture_output=True, text=True, timeout=timeout, env=env)
    # QEMU's own warnings about host features its TCG does not model are noise here.
    err = "\n".join(l for l in p.stderr.splitlines() if "TCG doesn't support requested feature" not in l)
    return p.returncode, p.stdout, err


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tests", required=True, help="the mpm_tests binary")
    ap.add_argument("--bench", required=True, help="the bench binary")
    args = ap.parse_args()
    qemu = shutil.which("qemu-x86_64")
    if not qemu:
        print("SKIPPED: qemu-x86_64 not installed (Debian package qemu-user; scripts/install-deps.sh installs it)")
        return 77
    with tempfile.TemporaryDirectory() as tmp:
        for cpu, lacks, can, cannot in CPUS:
            print(f"--- emulated {cpu} (no {lacks})", flush=True)
            rc, out, err = run(qemu, cpu, [args.tests, "--gtest_list_tests"])
            check(rc == 0 and "AllVariants/Agreement." in out,
                  f"{cpu}: mpm_tests starts and lists its tests (exit {rc}){': ' + err[-300:] if rc else ''}")
            rc, out, err = run(qemu, cpu, [args.tests, f"--gtest_filter={FILTER}", "--gtest_brief=1"])
            summary = "; ".join(l.strip() for l in out.splitlines() if l.startswith(("[  PASSED", "[  SKIPPED ]", "[  FAILED  ]"))
                                and "test" in l) or err.strip()[-300:]
            check(rc == 0 and "[  PASSED  ]" in out, f"{cpu}: the subset passes (exit {rc}): {summary}")
            skipped = out.count("processor lacks")
            check(skipped > 0, f"{cpu}: the tests that need {lacks} say they skip ({skipped} 'processor lacks' lines)")

            csv_path = os.path.join(tmp, f"{cpu}.csv")
            rc, out, err = run(qemu, cpu, [args.bench, f"--variant={','.join(can)}", "--cells=3", "--no-peak",
                                           "--benchmark_repetitions=1", "--benchmark_min_time=0.001", f"--csv={csv_path}"])
            rows = list(csv.DictReader(open(csv_path))) if rc == 0 and os.path.exists(csv_path) else []
            timed = sorted({r["variant"] for r in rows})
            check(rc == 0 and timed == sorted(can), f"{cpu}: bench times {', '.join(can)} (exit {rc}, rows for {timed})"
                  + (f": {err[-400:]}" if rc else ""))
            rc, out, err = run(qemu, cpu, [args.bench, f"--variant={cannot}", "--cells=3", "--no-peak"])
            named = lacks.replace("-", "").lower()[:6] in err.replace("-", "").lower()
            check(rc == 2 and "lacks" in err and named,
                  f"{cpu}: bench refuses {cannot} with exit 2 naming {lacks} (exit {rc}: {err.strip()[-200:]})")
    print(f"{'FAILED' if failures else 'passed'}: {len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

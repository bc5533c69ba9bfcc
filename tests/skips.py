"""Skips a user can see, shared by the Python ctest scripts (test_independent.py,
test_scenes.py, test_implicit.py): a variant this processor cannot run is left out, and the
script ends with one line naming what it left out and exits SKIP_CODE (ctest's
SKIP_RETURN_CODE, tests/CMakeLists.txt) when everything else passed, so that ctest reports
the test as skipped rather than passed. MPM_TEST_PRETEND_UNAVAILABLE=avx512 (comma-separated
variant names or instruction sets, as `bench --list --csv` writes them; avx2 matches avx2+fma)
makes a script treat those as unavailable too, to exercise the path on any machine.
"""
import os

SKIP_CODE = 77
PRETEND = "MPM_TEST_PRETEND_UNAVAILABLE"
ISA_NAMES = {"avx512": "AVX-512", "avx2+fma": "AVX2+FMA"}


def pretended_unavailable(name, isa):
    """Whether $MPM_TEST_PRETEND_UNAVAILABLE names the variant, its isa or a part of it (avx2 of avx2+fma)."""
    words = {w.strip() for w in os.environ.get(PRETEND, "").split(",") if w.strip()}
    return name in words or bool(isa) and (isa in words or bool(words & set(isa.split("+"))))


def skipped_line(untested):
    """The line that names the variants left out; untested: (name, isa) pairs."""
    isas = ", ".join(dict.fromkeys(ISA_NAMES.get(isa, isa.upper()) for _, isa in untested))
    pretend = f"; {PRETEND}={os.environ[PRETEND]}" if os.environ.get(PRETEND, "").strip() else ""
    return f"SKIPPED on this processor (no {isas}{pretend}): {', '.join(name for name, _ in untested)}"


def exit_code(ok, untested):
    """1 on any failure, SKIP_CODE when all passed but something was left out, else 0."""
    return 1 if not ok else SKIP_CODE if untested else 0

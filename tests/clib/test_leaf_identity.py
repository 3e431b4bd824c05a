"""The shadow stage's leaf-level fast paths give the plain forms' results bit for bit (renders
unchanged): cut_projection's filtered pairs against every pair compared in order, sort_seen's
merge of runs against an insertion sort, cut_hull's pairs four at a time (AVX2) against one at a
time, cl_occ_flat_within's early stop against the whole flatness, edge_crossing's
and cl_bez_sub_patch's constant-degree copies against the general code, box_projection's shared
terms against a plane evaluation per corner, wedge_ranges' whole range for a plane with every
control point inside against the hull's reach; on random hulls and on ties, near-ties, points on
the plane, extreme ranges and values not finite (leaf_identity.c)."""
import glob
import os
import re
import subprocess

from _paths import ROOT

CLIB = os.path.join(ROOT, "core", "clib")


def test_leaf_fast_paths_are_bit_identical(tmp_path):
    exe = str(tmp_path / "leaf_identity")
    others = [p for p in sorted(glob.glob(os.path.join(CLIB, "*.c")))
              if os.path.basename(p) not in ("shadow.c", "bezier.c")]
    # the library's optimisation (the Makefile's CFLAGS): it decides what is unrolled
    with open(os.path.join(ROOT, "Makefile")) as f:
        cflags = re.search(r"^CFLAGS \?= (.*)$", f.read(), re.M).group(1).split()
    subprocess.run(["cc", "-std=c11", "-D_GNU_SOURCE", *cflags, "-pthread", "-I" + CLIB, "-o", exe,
                    os.path.join(ROOT, "tests", "clib", "leaf_identity.c"), *others, "-lm"],
                   check=True)
    out = subprocess.run([exe], capture_output=True, text=True, check=True, timeout=300).stdout
    counts = {line.split()[0]: tuple(map(int, line.split()[1:])) for line in out.splitlines()}
    assert set(counts) == {"cut_projection", "edge_crossing", "sub_patch", "box_projection",
                           "sort_seen", "cut_pairs", "flat_within", "wedge_ranges"}, out
    for name, (cases, mismatches) in counts.items():
        assert cases >= 5000 and mismatches == 0, (name, cases, mismatches)

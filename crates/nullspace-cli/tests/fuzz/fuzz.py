#!/usr/bin/env python3
"""Malformed-input fuzzer for the `nullspace` CLI (a tool, not a test).

Runs every subcommand against broken user files and options and reports:
  PANIC     exit code 101 (a Rust panic)
  SIGNAL    killed by a signal (abort, segfault, ...)
  TIMEOUT   still running after the time limit
  MESSAGE   failed, but stderr is not one line starting with `error:` (warning: lines allowed)
  LEFTOVER  failed, but an output file/directory was left behind
  NANOUT    succeeded, but its output holds NaN/inf
Cases that succeed are listed as "accepted" (review them: some inputs should be accepted).

    python3 crates/nullspace-cli/tests/fuzz/fuzz.py [--bin target/debug/nullspace] [-k FILTER] [-v]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", "..", ".."))

ap = argparse.ArgumentParser()
ap.add_argument("--bin", default=os.path.join(ROOT, "target", "debug", "nullspace"))
ap.add_argument("-k", default="", help="only cases whose name contains this")
ap.add_argument("-v", action="store_true", help="print every case's stderr")
ap.add_argument("--timeout", type=float, default=60)
args = ap.parse_args()
BIN = args.bin
W = tempfile.mkdtemp(prefix="nsfuzz-")


def p(name):
    return os.path.join(W, name)


def run(argv, timeout=None):
    return subprocess.run([BIN] + argv, capture_output=True, text=True, timeout=timeout or args.timeout, cwd=W)


def must(argv):
    r = run(argv, timeout=600)
    if r.returncode != 0:
        sys.exit(f"setup failed: {argv}: {r.stderr}")


# ---------------------------------------------------------------- base files
must(["simulate", "table-3.2", "--constraints", "3", "--steps", "40", "--out", p("wipe.npz")])
must(["simulate", "fig-3.8", "--poses", "2", "--trajectories", "1", "--steps", "30", "--out", p("f38.npz")])
must(["learn-constraint", p("wipe.npz"), "--out", p("wc.json")])
must(["learn-policy", p("wipe.npz"), "--method", "lwcp", "--constraint-model", p("wc.json"), "--out", p("wp.json"),
      "--scale", "5"])
must(["learn", p("wipe.npz"), "--out", p("bundle")])
BASE = dict(np.load(p("wipe.npz")))
N, P = BASE["X"].shape
Q = BASE["U"].shape[1]
T = BASE["Phi_A"].shape[1]

cases = []  # (name, argv, outputs)


def case(name, argv, outs=()):
    cases.append((name, argv, list(outs)))


def npz(name, arrays, **kw):
    path = p(name + ".npz")
    np.savez(path, **arrays)
    return path


def mod(**changes):
    """BASE with arrays replaced (value) or removed (None)."""
    d = dict(BASE)
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return d


def write(name, text, mode="w"):
    path = p(name)
    with open(path, mode) as f:
        f.write(text)
    return path


def with_nan(a, val=np.nan, where=(3,)):
    a = a.copy()
    a[where] = val
    return a


# ---------------------------------------------------------------- broken .npz files
bad_npz = {}
bad_npz["nan_X"] = mod(X=with_nan(BASE["X"], np.nan, (3, 2)))
bad_npz["inf_U"] = mod(U=with_nan(BASE["U"], np.inf, (5, 1)))
bad_npz["nan_Phi"] = mod(Phi_A=with_nan(BASE["Phi_A"], np.nan, (7, 1, 2)))
bad_npz["nan_N"] = mod(N=with_nan(BASE["N"], -np.inf, (0, 0, 0)))
bad_npz["nan_Pi"] = mod(Pi=with_nan(BASE["Pi"], np.nan, (2, 2)))
bad_npz["rows_mismatch"] = mod(U=BASE["U"][:-3])
bad_npz["x_1d"] = mod(X=BASE["X"][:, 0].copy())
bad_npz["u_1d"] = mod(U=BASE["U"][:, 0].copy())
bad_npz["x_3d"] = mod(X=BASE["X"][:, :, None].copy())
bad_npz["phi_wrong_q"] = mod(Phi_A=BASE["Phi_A"][:, :, :-1].copy())
bad_npz["phi_2d"] = mod(Phi_A=BASE["Phi_A"][:, 0, :].copy())
bad_npz["phi_t0"] = mod(Phi_A=np.zeros((N, 0, Q)))
bad_npz["phi_rows"] = mod(Phi_A=BASE["Phi_A"][:-1].copy())
bad_npz["n_wrong"] = mod(N=BASE["N"][:, :, :-1].copy())
bad_npz["pi_wrong"] = mod(Pi=BASE["Pi"][:, :-1].copy())
bad_npz["missing_X"] = mod(X=None)
bad_npz["missing_U"] = mod(U=None)
bad_npz["extra_array"] = mod(speed=np.zeros(N))
bad_npz["empty_rows"] = {"X": np.zeros((0, P)), "U": np.zeros((0, Q))}
bad_npz["empty_cols_x"] = mod(X=np.zeros((N, 0)))
bad_npz["empty_cols_u"] = mod(U=np.zeros((N, 0)), U_full=None, Pi=None, N=None, Phi_A=None)
bad_npz["zero_scalar_x"] = mod(X=np.float64(1.0))
bad_npz["f32_all"] = {k: (v.astype(np.float32) if v.dtype == np.float64 else v) for k, v in BASE.items()}
bad_npz["int_X"] = mod(X=np.round(BASE["X"] * 100).astype(np.int64))
bad_npz["int32_labels"] = mod(constraint=BASE["constraint"].astype(np.int32))
bad_npz["uint8_labels"] = mod(constraint=BASE["constraint"].astype(np.uint8))
bad_npz["float_labels"] = mod(constraint=BASE["constraint"].astype(np.float64))
bad_npz["bool_labels"] = mod(constraint=(BASE["constraint"] > 0))
bad_npz["fortran"] = {k: np.asfortranarray(v) for k, v in BASE.items()}
bad_npz["bigendian"] = {k: v.astype(v.dtype.newbyteorder(">")) for k, v in BASE.items()}
bad_npz["complex_X"] = mod(X=BASE["X"].astype(np.complex128))
bad_npz["object_X"] = mod(X=BASE["X"].astype(object))
bad_npz["zero_U"] = mod(U=np.zeros_like(BASE["U"]))
bad_npz["single"] = {k: v[:1].copy() for k, v in BASE.items()}
bad_npz["two"] = {k: v[:2].copy() for k, v in BASE.items()}
bad_npz["huge_P"] = {"X": np.random.default_rng(0).normal(size=(8, 500)), "U": np.random.default_rng(1).normal(size=(8, 3))}
bad_npz["huge_Q"] = {"X": np.random.default_rng(0).normal(size=(8, 3)), "U": np.random.default_rng(1).normal(size=(8, 300))}
bad_npz["labels_short"] = mod(constraint=BASE["constraint"][:-1].copy())
bad_npz["labels_2d"] = mod(constraint=BASE["constraint"][:, None].copy())
bad_npz["labels_neg"] = mod(constraint=BASE["constraint"] - 1000)
bad_npz["labels_huge"] = mod(constraint=BASE["constraint"] + np.iinfo(np.int64).max - 5)
bad_npz["labels_min"] = mod(constraint=np.full(N, np.iinfo(np.int64).min))
bad_npz["labels_each"] = mod(constraint=np.arange(N))
bad_npz["step_neg"] = mod(step=-BASE["step"] - 1)
bad_npz["pose_huge"] = mod(pose=np.full(N, np.iinfo(np.int64).max))
bad_npz["huge_values"] = mod(X=BASE["X"] * 1e300)
bad_npz["big_phi"] = mod(Phi_A=BASE["Phi_A"] * 1e300)
bad_npz["big_u"] = mod(U=BASE["U"] * 1e300)
bad_npz["big_x"] = mod(X=BASE["X"] * 1e200)
bad_npz["subnormal_u"] = mod(U=BASE["U"] * 1e-310)
bad_npz["phi_T6"] = mod(Phi_A=BASE["Phi_A"][:, :6, :].copy())
bad_npz["tiny_values"] = mod(X=BASE["X"] * 1e-300, U=BASE["U"] * 1e-300)
bad_npz["const_X"] = mod(X=np.ones_like(BASE["X"]))
bad_npz["no_phi"] = mod(Phi_A=None, N=None)
bad_npz["only_XU"] = {"X": BASE["X"], "U": BASE["U"]}
bad_npz["xu_other_P"] = {"X": BASE["X"][:, :5].copy(), "U": BASE["U"]}
bad_npz["xu_other_Q"] = {"X": BASE["X"], "U": BASE["U"][:, :3].copy(), "constraint": BASE["constraint"]}

phib = np.concatenate([BASE["X"], np.ones((N, 1))], axis=1)
bad_npz["phib_ok"] = mod(Phi_b=phib)
bad_npz["phib_nan"] = mod(Phi_b=with_nan(phib, np.nan, (4, 1)))
bad_npz["phib_rows"] = mod(Phi_b=phib[:-2].copy())
bad_npz["phib_1d"] = mod(Phi_b=phib[:, 0].copy())
bad_npz["phib_3d"] = mod(Phi_b=phib[:, :, None].copy())
bad_npz["phib_empty"] = mod(Phi_b=np.zeros((N, 0)))
bad_npz["phib_f32"] = mod(Phi_b=phib.astype(np.float32))
bad_npz["phib_huge"] = mod(Phi_b=phib * 1e300)
bad_npz["no_ufull"] = mod(U_full=None)
bad_npz["ufull_nan"] = mod(U_full=with_nan(BASE["U_full"], np.nan, (2, 2)))

npz_files = {k: npz(k, v) for k, v in bad_npz.items()}

# non-zip, zip with junk members, truncated zip
npz_files["not_zip"] = write("not_zip.npz", "this is not a zip file\n")
npz_files["empty_file"] = write("empty_file.npz", "")
with zipfile.ZipFile(p("junk_member.npz"), "w") as z:
    z.writestr("X.npy", b"garbage that is not npy")
    z.writestr("U.npy", b"\x93NUMPY garbage")
npz_files["junk_member"] = p("junk_member.npz")
with zipfile.ZipFile(p("txt_member.npz"), "w") as z:
    z.writestr("readme.txt", "hello")
npz_files["txt_member"] = p("txt_member.npz")
with zipfile.ZipFile(p("empty_zip.npz"), "w") as z:
    pass
npz_files["empty_zip"] = p("empty_zip.npz")
raw = open(p("wipe.npz"), "rb").read()
npz_files["truncated"] = write("truncated.npz", raw[: len(raw) // 2], "wb")
npz_files["directory"] = p("adir.npz")
os.makedirs(p("adir.npz"), exist_ok=True)
npz_files["nonexistent"] = p("nope.npz")
npz_files["matlab"] = write("arm.mat", "MATLAB 5.0 MAT-file, Platform: GLNXA64\x00\x01\x02")
npz_files["hdf5"] = write("arm.h5", b"\x89HDF\r\n\x1a\n\x00\x00", "wb")
npz_files["csv_text"] = write("text.npz", "0.1,0.2\n0.3,0.4\n")
# npy header lying about the shape
import io

buf = io.BytesIO()
np.save(buf, BASE["X"])
b = buf.getvalue().replace(b"(120, 9)", b"(120, 99)".ljust(8)[:9]) if b"(120, 9)" in buf.getvalue() else buf.getvalue()
b = buf.getvalue().replace(b"(120, 9), ", b"(999999, 9),")
with zipfile.ZipFile(p("lying_header.npz"), "w") as z:
    z.writestr("X.npy", b)
    bu = io.BytesIO()
    np.save(bu, BASE["U"])
    z.writestr("U.npy", bu.getvalue())
npz_files["lying_header"] = p("lying_header.npz")
# a .npz compressed with savez_compressed
np.savez_compressed(p("compressed.npz"), **BASE)
npz_files["compressed"] = p("compressed.npz")

for k, f in npz_files.items():
    o = p(f"out-{k}")
    case(f"lc/{k}", ["learn-constraint", f, "--out", o + ".json"], [o + ".json"])
    case(f"lc-id/{k}", ["learn-constraint", f, "--phi", "identity", "--out", o + "-id.json"], [o + "-id.json"])
    case(f"lp-lwcc/{k}", ["learn-policy", f, "--method", "lwcc", "--out", o + "-lwcc.json"], [o + "-lwcc.json"])
    case(f"lp-dpl/{k}", ["learn-policy", f, "--method", "dpl", "--out", o + "-dpl.json"], [o + "-dpl.json"])
    case(f"lp-lwcp/{k}", ["learn-policy", f, "--method", "lwcp", "--constraint-model", p("wc.json"),
                          "--out", o + "-lwcp.json"], [o + "-lwcp.json"])
    case(f"lp-truen/{k}", ["learn-policy", f, "--method", "lwcp", "--true-n", "--out", o + "-tn.json"],
         [o + "-tn.json"])
    case(f"pred/{k}", ["predict", p("wp.json"), f, "--out", o + "-pred.npz"], [o + "-pred.npz"])
    case(f"predb/{k}", ["predict", p("bundle"), f, "--out", o + "-predb.npz"], [o + "-predb.npz"])
    case(f"eval/{k}", ["evaluate", p("wp.json"), f, "--json", o + "-eval.json"], [o + "-eval.json"])
    case(f"learn/{k}", ["learn", f, "--out", o + "-bundle"], [o + "-bundle"])
    case(f"learn-rbf/{k}", ["learn", f, "--state-dependent", "rbf:3", "--out", o + "-bundle-rbf"],
         [o + "-bundle-rbf"])
    case(f"lc-rbf/{k}", ["learn-constraint", f, "--phi", "rbf:3", "--out", o + "-rbf.json"], [o + "-rbf.json"])
    for tf in ["data", "constant", "state", "fk"]:
        case(f"lc-forced-{tf}/{k}", ["learn-constraint", f, "--method", "forced", "--task-features", tf, "--phi", "axes",
                                     "--out", o + f"-forced-{tf}.json"], [o + f"-forced-{tf}.json"])
    case(f"learn-forced/{k}", ["learn", f, "--robot", "lwr3", "--jacobian", "axes", "--task-features", "fk", "--out",
                               o + "-bundle-forced"], [o + "-bundle-forced"])
    case(f"lc-base/{k}", ["learn-constraint", f, "--method", "baseline", "--phi", "identity", "--out",
                          o + "-bl.json"], [o + "-bl.json"])

for k in ["f38"]:
    f = p("f38.npz")
    case("lc-jac/f38", ["learn-constraint", f, "--phi", "jacobian", "--out", p("o-jac.json")], [p("o-jac.json")])
    case("lc-axes/f38", ["learn-constraint", f, "--phi", "axes", "--out", p("o-axes.json")], [p("o-axes.json")])
    case("learn-robot/f38", ["learn", f, "--robot", "lwr3", "--out", p("o-rb")], [p("o-rb")])
    case("learn-robot-ur5/f38", ["learn", f, "--robot", "ur5", "--out", p("o-rb5")], [p("o-rb5")])

# ---------------------------------------------------------------- Dataset CSV
rng = np.random.default_rng(3)


def ds_csv(rows=30, p_=3, q_=3, extra_cols=(), extra_vals=None):
    hdr = [f"x{i}" for i in range(p_)] + [f"u{i}" for i in range(q_)] + list(extra_cols)
    lines = [",".join(hdr)]
    for r in range(rows):
        vals = list(rng.normal(size=p_ + q_))
        if extra_vals:
            vals += extra_vals(r)
        lines.append(",".join(repr(float(v)) for v in vals))
    return lines


def layout_variants(lines):
    """The same table as spreadsheet tools and other exporters lay it out."""
    v = {"ok": "\n".join(lines) + "\n"}
    v["bom"] = "\ufeff" + v["ok"]
    v["crlf"] = "\r\n".join(lines) + "\r\n"
    v["trailing_comma"] = "\n".join(l + "," for l in lines) + "\n"
    v["trailing_comma_data"] = "\n".join([lines[0]] + [l + "," for l in lines[1:]]) + "\n"
    v["blank_lines"] = "\n\n".join(lines) + "\n\n\n"
    v["quoted"] = "\n".join(",".join(f'"{c}"' for c in l.split(",")) for l in lines) + "\n"
    return v


good = ds_csv()
csvs = layout_variants(good)
csvs["sci"] = "\n".join([good[0]] + [",".join(f"{float(c):.6E}" for c in l.split(",")) for l in good[1:]]) + "\n"
csvs["header_only"] = good[0] + "\n"
csvs["header_only_nonl"] = good[0]
csvs["empty"] = ""
csvs["nonnumeric"] = "\n".join(good[:5] + [good[5].replace(good[5].split(",")[2], "abc", 1)] + good[6:]) + "\n"
csvs["nan_cell"] = "\n".join(good[:5] + [good[5].replace(good[5].split(",")[2], "NaN", 1)] + good[6:]) + "\n"
csvs["inf_cell"] = "\n".join(good[:5] + [good[5].replace(good[5].split(",")[2], "inf", 1)] + good[6:]) + "\n"
csvs["empty_cell"] = "\n".join(good[:5] + [good[5].replace(good[5].split(",")[2], "", 1)] + good[6:]) + "\n"
csvs["dup_col"] = "\n".join([good[0].replace("x1", "x0")] + good[1:]) + "\n"
csvs["ragged"] = "\n".join(good[:5] + [good[5] + ",1.0"] + good[6:]) + "\n"
csvs["short_row"] = "\n".join(good[:5] + [",".join(good[5].split(",")[:-1])] + good[6:]) + "\n"
csvs["single_row"] = "\n".join(good[:2]) + "\n"
csvs["two_rows"] = "\n".join(good[:3]) + "\n"
csvs["semicolon"] = "\n".join(l.replace(",", ";") for l in good) + "\n"
csvs["tab"] = "\n".join(l.replace(",", "\t") for l in good) + "\n"
csvs["decimal_comma"] = "\n".join(
    [good[0].replace(",", ";")] + [";".join(c.replace(".", ",") for c in l.split(",")) for l in good[1:]]) + "\n"
csvs["gap_x"] = "\n".join([good[0].replace("x1", "x2").replace("x2,u", "x3,u", 0)] + good[1:]) + "\n"
csvs["unknown_col"] = "\n".join([good[0] + ",speed"] + [l + ",1" for l in good[1:]]) + "\n"
csvs["labels"] = "\n".join([good[0] + ",constraint"] + [l + f",{i % 2}" for i, l in enumerate(good[1:])]) + "\n"
csvs["labels_float"] = "\n".join([good[0] + ",constraint"] + [l + f",{i % 2}.0" for i, l in enumerate(good[1:])]) + "\n"
csvs["labels_huge"] = "\n".join([good[0] + ",constraint"] + [l + ",99999999999999999999" for l in good[1:]]) + "\n"
csvs["labels_neg"] = "\n".join([good[0] + ",constraint"] + [l + ",-9223372036854775808" for l in good[1:]]) + "\n"
csvs["phi_incomplete"] = "\n".join([good[0] + ",Phi_A_0_0,Phi_A_0_1"] + [l + ",1,2" for l in good[1:]]) + "\n"
csvs["phi_ok"] = "\n".join([good[0] + "," + ",".join(f"Phi_A_0_{j}" for j in range(3))] +
                           [l + ",1,0,0" for l in good[1:]]) + "\n"
csvs["phi_huge_index"] = "\n".join([good[0] + ",Phi_A_99999999999999999999_0"] + [l + ",1" for l in good[1:]]) + "\n"
csvs["x_huge_index"] = "\n".join([good[0] + ",x99999999999"] + [l + ",1" for l in good[1:]]) + "\n"
csvs["x_index_18446744073709551615"] = "\n".join([good[0] + ",x18446744073709551615"] + [l + ",1" for l in good[1:]]) + "\n"
csvs["n_big_index"] = "\n".join([good[0] + ",N_100000_100000"] + [l + ",1" for l in good[1:]]) + "\n"
csvs["u_zero"] = "\n".join([good[0]] + [",".join(l.split(",")[:3] + ["0", "0", "0"]) for l in good[1:]]) + "\n"
csvs["latin1"] = (good[0] + ",\xe9\n" + "\n".join(l + ",1" for l in good[1:]) + "\n")
csvs["invalid_utf8"] = None  # bytes, below
csvs["nul_bytes"] = "\n".join(good[:3]) + "\n\x00\x00\x00\n" + "\n".join(good[3:]) + "\n"
csvs["only_newlines"] = "\n\n\n"
csvs["no_header"] = "\n".join(good[1:]) + "\n"
csvs["whitespace_header"] = " , , \n1,2,3\n"
csvs["unclosed_quote"] = "\n".join(good[:5] + ['"' + good[5]] + good[6:]) + "\n"
csvs["hex_float"] = "\n".join(good[:5] + [good[5].replace(good[5].split(",")[2], "0x1p3", 1)] + good[6:]) + "\n"
csvs["huge_float"] = "\n".join(good[:5] + [good[5].replace(good[5].split(",")[2], "1e999", 1)] + good[6:]) + "\n"

csv_files = {}
for k, t in csvs.items():
    if t is None:
        path = p(f"ds_{k}.csv")
        open(path, "wb").write(good[0].encode() + b"\n" + b"1.0,\xff\xfe,3,4,5,6\n")
    else:
        path = write(f"ds_{k}.csv", t, "w")
    csv_files["ds_" + k] = path

# ---------------------------------------------------------------- ROS-bag CSV


def ros(rows=40, cols=("field.position0", "field.position1", "field.position2"), t0=1_600_000_000_000_000_000,
        dt=20_000_000, extra=None, time_name="%time"):
    hdr = [time_name, "field.header.seq"] + list(cols)
    lines = [",".join(hdr)]
    for r in range(rows):
        t = t0 + r * dt
        vals = [np.sin(0.1 * r + j) for j in range(len(cols))]
        lines.append(",".join([str(t), str(r)] + [repr(float(v)) for v in vals]))
    return lines


rg = ros()
rcs = layout_variants(rg)
rcs["sci_time"] = "\n".join([rg[0]] + [",".join([f"{float(l.split(',')[0]):.9e}"] + l.split(",")[1:]) for l in rg[1:]]) + "\n"
rcs["sec_time"] = "\n".join([rg[0]] + [",".join([f"{int(l.split(',')[0]) / 1e9:.6f}"] + l.split(",")[1:]) for l in rg[1:]]) + "\n"
rcs["header_only"] = rg[0] + "\n"
rcs["nonnumeric"] = "\n".join(rg[:5] + [rg[5].rsplit(",", 1)[0] + ",abc"] + rg[6:]) + "\n"
rcs["nan"] = "\n".join(rg[:5] + [rg[5].rsplit(",", 1)[0] + ",nan"] + rg[6:]) + "\n"
rcs["dup_col"] = "\n".join([rg[0].replace("position1", "position0")] + rg[1:]) + "\n"
rcs["nonincreasing"] = "\n".join(rg[:10] + [rg[8]] + rg[11:]) + "\n"
rcs["equal_time"] = "\n".join(rg[:10] + [rg[9].split(",", 1)[0] + "," + rg[10].split(",", 1)[1]] + rg[11:]) + "\n"
rcs["decreasing"] = "\n".join([rg[0]] + rg[1:][::-1]) + "\n"
rcs["short"] = "\n".join(rg[:6]) + "\n"
rcs["one_row"] = "\n".join(rg[:2]) + "\n"
rcs["window_exact"] = "\n".join(rg[:10]) + "\n"
rcs["no_time"] = "\n".join(",".join(l.split(",")[2:]) for l in rg) + "\n"
rcs["only_time"] = "\n".join(l.split(",")[0] for l in rg) + "\n"
rcs["neg_time"] = "\n".join([rg[0]] + [",".join([str(-10**18 + i)] + l.split(",")[1:]) for i, l in enumerate(rg[1:])]) + "\n"
rcs["time_overflow"] = "\n".join([rg[0]] + [",".join([str(2**63 - 40 + i)] + l.split(",")[1:]) for i, l in enumerate(rg[1:])]) + "\n"
rcs["time_u64"] = "\n".join([rg[0]] + [",".join([str(2**64 - 40 + i)] + l.split(",")[1:]) for i, l in enumerate(rg[1:])]) + "\n"
rcs["time_span_overflow"] = "\n".join([rg[0]] + [",".join([str(-2**63 + 1 if i == 0 else 2**63 - 40 + i)] + l.split(",")[1:]) for i, l in enumerate(rg[1:])]) + "\n"
rcs["time_1ns"] = "\n".join([rg[0]] + [",".join([str(i)] + l.split(",")[1:]) for i, l in enumerate(rg[1:])]) + "\n"
rcs["const_values"] = "\n".join([rg[0]] + [",".join(l.split(",")[:2] + ["1.0", "1.0", "1.0"]) for l in rg[1:]]) + "\n"
rcs["jumpy"] = "\n".join([rg[0]] + [",".join(l.split(",")[:2] + [str((-1) ** i * 1e6)] * 3) for i, l in enumerate(rg[1:])]) + "\n"
rcs["huge_values"] = "\n".join([rg[0]] + [",".join(l.split(",")[:2] + [repr(1e300 * (i + 1) / 40)] * 3) for i, l in enumerate(rg[1:])]) + "\n"
q = ["pose.orientation.x", "pose.orientation.y", "pose.orientation.z", "pose.orientation.w"]
rq = ros(cols=q)
rcs["quat_zero"] = "\n".join([rq[0]] + [",".join(l.split(",")[:2] + ["0", "0", "0", "0"]) for l in rq[1:]]) + "\n"
rcs["quat_missing"] = "\n".join(",".join(l.split(",")[:-1]) for l in rq) + "\n"
rcs["quat_ok"] = "\n".join(rq) + "\n"
rcs["quat_flipall"] = "\n".join([rq[0]] + [",".join(l.split(",")[:2] + [str((-1) ** i * v) for v in (0.0, 0.0, 0.0, 1.0)]) for i, l in enumerate(rq[1:])]) + "\n"
rcs["quat_tiny"] = "\n".join([rq[0]] + [",".join(l.split(",")[:2] + ["1e-320", "0", "0", "0"]) for l in rq[1:]]) + "\n"
rcs["joint_state_names"] = "\n".join(
    ["%time,field.header.seq,field.name0,field.position0,field.position1"] +
    [f"{1_600_000_000_000_000_000 + i * 20_000_000},{i},joint_a,{np.sin(0.1 * i)},{np.cos(0.1 * i)}" for i in range(40)]) + "\n"
rcs["many_cols"] = "\n".join([",".join(["%time"] + [f"c{j}" for j in range(300)])] +
                             [",".join([str(i * 10_000_000)] + [repr(float(np.sin(0.1 * i + j))) for j in range(300)]) for i in range(20)]) + "\n"

ros_files = {}
for k, t in rcs.items():
    ros_files["ros_" + k] = write(f"ros_{k}.csv", t)

for k, f in {**csv_files, **ros_files}.items():
    o = p(f"out-{k}")
    case(f"learn/{k}", ["learn", f, "--out", o + "-b"], [o + "-b"])
    case(f"learn-dim/{k}", ["learn", f, "--dim", "1", "--out", o + "-bd"], [o + "-bd"])
    case(f"learn-rbf/{k}", ["learn", f, "--state-dependent", "rbf:2", "--out", o + "-brbf"], [o + "-brbf"])
    case(f"learn-robot/{k}", ["learn", f, "--robot", "lwr3", "--out", o + "-brob"], [o + "-brob"])
    case(f"predb-csv/{k}", ["predict", p("bundle"), f, "--out", o + "-pb.csv"], [o + "-pb.csv"])
    case(f"lp-centres/{k}", ["learn-policy", p("wipe.npz"), "--method", "lwcc", "--centres", f, "--var", "0.1",
                             "--out", o + "-lpc.json"], [o + "-lpc.json"])
for k in ["ros_ok", "ros_quat_ok"]:
    f = ros_files[k]
    o = p(f"out-opt-{k}")
    for name, extra in [("win_even", ["--window", "8"]), ("win0", ["--window", "0"]), ("win1", ["--window", "1"]),
                        ("win_huge", ["--window", "100001"]), ("order0", ["--order", "0"]),
                        ("order_eq", ["--order", "9"]), ("order_big", ["--order", "50", "--window", "51"]),
                        ("jump0", ["--jump-factor", "0"]), ("jump_neg", ["--jump-factor", "-1"]),
                        ("jump_nan", ["--jump-factor", "NaN"]), ("jump_inf", ["--jump-factor", "inf"]),
                        ("flip0", ["--max-flip-rows", "0"]), ("flip_huge", ["--max-flip-rows", "1000000"]),
                        ("cols_unknown", ["--columns", "nope"]), ("cols_empty", ["--columns", ""]),
                        ("cols_comma", ["--columns", ","]), ("cols_dup", ["--columns", "field.position0,field.position0"]),
                        ("cols_time", ["--columns", "%time"]), ("cols_seq", ["--columns", "field.header.seq"]),
                        ("timecol_unknown", ["--time-column", "nope"]),
                        ("timecol_state", ["--time-column", "field.position0"]),
                        ("timecol_seq", ["--time-column", "field.header.seq"]),
                        ("interval", ["--velocity-at", "interval"]), ("vel_bad", ["--velocity-at", "x"]),
                        ("scale0", ["--scale", "0"]), ("scale_neg", ["--scale", "-1"]), ("scale_nan", ["--scale", "NaN"]),
                        ("scale_inf", ["--scale", "inf"]), ("scale_huge", ["--scale", "1e300"]),
                        ("scale_tiny", ["--scale", "1e-300"]),
                        ("dim0", ["--dim", "0"]), ("dim_big", ["--dim", "3"]), ("dim_huge", ["--dim", "1000"]),
                        ("seed_huge", ["--seed", "18446744073709551615"]), ("method_bad", ["--method", "dpl"]),
                        ("rbf0", ["--state-dependent", "rbf:0"]), ("rbf_bad", ["--state-dependent", "rbf:x"]),
                        ("rbf_huge", ["--state-dependent", "rbf:100000"]), ("rbf_noprefix", ["--state-dependent", "3"]),
                        ("robot_and_rbf", ["--robot", "lwr3", "--state-dependent", "rbf:2"]),
                        ("robot_bad", ["--robot", "nope"]), ("jac_bad", ["--robot", "lwr3", "--jacobian", "x"]),
                        ("jac_norobot", ["--jacobian", "axes"]), ("tf_bad", ["--task-features", "x"]),
                        ("tf_const", ["--task-features", "constant"]), ("tf_state", ["--task-features", "state"]),
                        ("tf_fk_norobot", ["--task-features", "fk"]),
                        ("tf_fk", ["--task-features", "fk", "--robot", "lwr3"])]:
        case(f"learn-opt/{k}/{name}", ["learn", f, "--out", o + name] + extra, [o + name])

# mixing files
case("learn-mix/P", ["learn", ros_files["ros_ok"], ros_files["ros_quat_ok"], "--out", p("o-mix")], [p("o-mix")])
case("learn-mix/npzcsv", ["learn", p("wipe.npz"), csv_files["ds_ok"], "--out", p("o-mix2")], [p("o-mix2")])
case("learn-mix/same", ["learn", ros_files["ros_ok"], ros_files["ros_ok"], "--out", p("o-mix3")], [p("o-mix3")])
case("learn-mix/phi_some", ["learn", p("wipe.npz"), npz_files["no_phi"], "--out", p("o-mix4")], [p("o-mix4")])
case("learn/unknown_ext", ["learn", write("data.txt", rcs["ok"]), "--out", p("o-txt")], [p("o-txt")])
case("learn/no_ext", ["learn", write("data", rcs["ok"]), "--out", p("o-noext")], [p("o-noext")])
case("learn/npz_as_csv", ["learn", write("npzcsv.csv", raw[:200].decode("latin1")), "--out", p("o-nc")], [p("o-nc")])
case("learn/csv_as_npz", ["learn", write("csvnpz.npz", rcs["ok"]), "--out", p("o-cn")], [p("o-cn")])

# ---------------------------------------------------------------- model / policy JSON, robot TOML
wp = json.load(open(p("wp.json")))
wc = json.load(open(p("wc.json")))
txt_wp = open(p("wp.json")).read()
txt_wc = open(p("wc.json")).read()


def jdump(name, obj):
    return write(name, json.dumps(obj))


def edit(obj, path, value):
    import copy
    o = copy.deepcopy(obj)
    cur = o
    for k in path[:-1]:
        cur = cur[k]
    if value is KeyError:
        del cur[path[-1]]
    else:
        cur[path[-1]] = value
    return o


pol = {}
pol["truncated"] = write("pol_trunc.json", txt_wp[: len(txt_wp) // 2])
pol["empty"] = write("pol_empty.json", "")
pol["not_json"] = write("pol_nj.json", "hello")
pol["array"] = write("pol_arr.json", "[]")
pol["constraint_model"] = p("wc.json")
pol["bundle_json"] = p("bundle/bundle.json")
for k in wp:
    pol[f"miss_{k}"] = jdump(f"pol_miss_{k}.json", edit(wp, [k], KeyError))
    pol[f"type_{k}"] = jdump(f"pol_type_{k}.json", edit(wp, [k], "x"))
    pol[f"null_{k}"] = jdump(f"pol_null_{k}.json", edit(wp, [k], None))
pol["extra_key"] = jdump("pol_extra.json", {**wp, "zzz": 1})
pol["centres_short"] = jdump("pol_cs.json", edit(wp, ["centres", 0], wp["centres"][0][:-1]))
pol["centres_empty"] = jdump("pol_ce.json", edit(wp, ["centres"], []))
pol["var0"] = jdump("pol_v0.json", edit(wp, ["var"], 0))
pol["var_neg"] = jdump("pol_vn.json", edit(wp, ["var"], -1))
pol["var_huge"] = jdump("pol_vh.json", edit(wp, ["var"], 1e308))
pol["var_str_nan"] = write("pol_vnan.json", txt_wp.replace('"var":', '"var":NaN,"_v":'))
pol["big_number"] = write("pol_bign.json", txt_wp.replace('"var":', '"var":1e999,"_v":'))
for k, v in wp.items():
    if isinstance(v, list) and v and isinstance(v[0], list):
        pol[f"{k}_short"] = jdump(f"pol_{k}_short.json", edit(wp, [k], v[:-1]))
        pol[f"{k}_row_short"] = jdump(f"pol_{k}_rs.json", edit(wp, [k, 0], v[0][:-1]))
        if v[0] and isinstance(v[0][0], list):
            pol[f"{k}_inner_short"] = jdump(f"pol_{k}_is.json", edit(wp, [k, 0, 0], v[0][0][:-1]))
    elif isinstance(v, list):
        pol[f"{k}_short"] = jdump(f"pol_{k}_short.json", edit(wp, [k], v[:-1]))
pol["q_mismatch"] = npz_files["xu_other_Q"]
print("policy keys:", list(wp.keys()))

for k, f in pol.items():
    o = p(f"out-pol-{k}")
    case(f"pred-pol/{k}", ["predict", f, p("wipe.npz"), "--out", o + ".npz"], [o + ".npz"])
    case(f"eval-pol/{k}", ["evaluate", f, p("wipe.npz"), "--json", o + ".json"], [o + ".json"])
case("pred-pol/mismatched_P", ["predict", p("wp.json"), p("f38.npz"), "--out", p("o-mp.npz")], [p("o-mp.npz")])
case("eval-pol/mismatched_P", ["evaluate", p("wp.json"), p("f38.npz")], [])

con = {}
con["truncated"] = write("con_trunc.json", txt_wc[: len(txt_wc) // 2])
con["empty"] = write("con_empty.json", "")
con["policy"] = p("wp.json")
for k in wc:
    con[f"miss_{k}"] = jdump(f"con_miss_{k}.json", edit(wc, [k], KeyError))
    con[f"type_{k}"] = jdump(f"con_type_{k}.json", edit(wc, [k], "x"))
g0 = wc["groups"][0]
for k in g0:
    con[f"g_miss_{k}"] = jdump(f"con_g_miss_{k}.json", edit(wc, ["groups", 0, k], KeyError))
    con[f"g_type_{k}"] = jdump(f"con_g_type_{k}.json", edit(wc, ["groups", 0, k], "x"))
    con[f"g_null_{k}"] = jdump(f"con_g_null_{k}.json", edit(wc, ["groups", 0, k], None))
con["group_missing"] = jdump("con_gm.json", edit(wc, ["groups"], wc["groups"][1:]))
con["groups_empty"] = jdump("con_ge.json", edit(wc, ["groups"], []))
con["group_dup"] = jdump("con_gd.json", edit(wc, ["groups"], wc["groups"] + wc["groups"][:1]))
con["dim0"] = jdump("con_d0.json", edit(wc, ["groups", 0, "dim"], 0))
con["dim_big"] = jdump("con_db.json", edit(wc, ["groups", 0, "dim"], 100))
con["dim_neg"] = jdump("con_dn.json", edit(wc, ["groups", 0, "dim"], -1))
if "lambda" in g0:
    con["lambda_short_row"] = jdump("con_lsr.json", edit(wc, ["groups", 0, "lambda", 0], g0["lambda"][0][:-1]))
    con["lambda_rows"] = jdump("con_lr.json", edit(wc, ["groups", 0, "lambda"], g0["lambda"][:-1]))
    con["lambda_empty"] = jdump("con_le.json", edit(wc, ["groups", 0, "lambda"], []))
    con["lambda_zero"] = jdump("con_lz.json", edit(wc, ["groups", 0, "lambda"], [[0.0] * len(r) for r in g0["lambda"]]))
con["p_wrong"] = jdump("con_pw.json", edit(wc, ["p"], wc["p"] + 1))
con["q_wrong"] = jdump("con_qw.json", edit(wc, ["q"], wc["q"] + 1))
con["version"] = jdump("con_v.json", edit(wc, ["version"], 99))
con["format"] = jdump("con_f.json", edit(wc, ["format"], "other"))
print("constraint keys:", list(wc.keys()), "group keys:", list(g0.keys()))
for k, f in con.items():
    o = p(f"out-con-{k}")
    case(f"lp-con/{k}", ["learn-policy", p("wipe.npz"), "--method", "lwcp", "--constraint-model", f, "--out",
                         o + ".json"], [o + ".json"])
case("lp-con/other_data", ["learn-policy", p("f38.npz"), "--method", "lwcp", "--constraint-model", p("wc.json"),
                           "--out", p("o-cod.json")], [p("o-cod.json")])
case("lp-con/labels_missing_group", ["learn-policy", npz_files["labels_neg"], "--method", "lwcp", "--constraint-model",
                                     p("wc.json"), "--out", p("o-clm.json")], [p("o-clm.json")])
case("lp-con/jac", ["learn-policy", p("wipe.npz"), "--method", "lwcp", "--constraint-model",
                    jdump("con_jac_ref.json", wc), "--out", p("o-cj.json")], [p("o-cj.json")])

robots = {}
robots["zero_joints"] = write("r0.toml", 'name = "x"\njoint = []\n')
robots["no_joints"] = write("r1.toml", 'name = "x"\n')


def arm(file, joints=7, odd=None, d="0.1", a="0", alpha="0", limit="1"):
    """A robot TOML of `joints` equal joints; joint 3 gets the fields in `odd` instead."""
    def joint(i):
        f = {"d": d, "a": a, "alpha": alpha, "limit": limit, **((odd or {}) if i == 2 else {})}
        return "[[joint]]\n" + "".join(f"{k} = {v}\n" for k, v in f.items())
    return write(file, 'name = "x"\n' + "".join(joint(i) for i in range(joints)))


robots["nan_dh"] = arm("r2.toml", odd={"d": "nan"})
robots["inf_dh"] = arm("r3.toml", odd={"a": "inf"})
robots["huge_dh"] = arm("r3b.toml", d="1e300", a="1e300")
robots["limit0"] = arm("r4.toml", limit="0")
robots["limit_huge"] = arm("r4b.toml", limit="1e300")
robots["three"] = arm("r5.toml", 3, a="0.2", alpha="1")
robots["one"] = arm("r5b.toml", 1, a="0.2", alpha="1")
robots["forty"] = arm("r5c.toml", 40, a="0.2", alpha="1")
robots["truncated"] = write("r6.toml", 'name = "x"\n[[joint]\nd = 0.1')
robots["wrong_type"] = write("r7.toml", 'name = 3\n[[joint]]\nd = "a"\na = 0\nalpha = 0\nlimit = 1\n')
robots["empty"] = write("r8.toml", "")
robots["binary"] = write("r9.toml", raw[:300].decode("latin1"))
robots["zero_length"] = write("r10.toml", 'name = "x"\n' + "".join(
    f"[[joint]]\nd = 0\na = 0\nalpha = 0\nlimit = 1\n" for i in range(7)))
robots["dir"] = p("adir.npz")
robots["missing"] = p("nope.toml")
for k, f in robots.items():
    o = p(f"out-rob-{k}")
    case(f"sim-robot/{k}", ["simulate", "fig-3.8", "--robot", f, "--poses", "1", "--trajectories", "1", "--steps", "5",
                            "--out", o + ".npz"], [o + ".npz"])
    case(f"sim36-robot/{k}", ["simulate", "fig-3.6", "--robot", f, "--poses", "1", "--trajectories", "1", "--steps",
                              "5", "--out", o + "-36.npz"], [o + "-36.npz"])
    case(f"lc-robot/{k}", ["learn-constraint", p("f38.npz"), "--phi", "jacobian", "--robot", f, "--out", o + ".json"],
         [o + ".json"])
    case(f"lc-robot-axes/{k}", ["learn-constraint", p("f38.npz"), "--phi", "axes", "--robot", f, "--out",
                                o + "-ax.json"], [o + "-ax.json"])
    case(f"learn-robot/{k}", ["learn", p("f38.npz"), "--robot", f, "--out", o + "-b"], [o + "-b"])
    case(f"learn-robot-axes/{k}", ["learn", p("f38.npz"), "--robot", f, "--jacobian", "axes", "--out", o + "-bax"],
         [o + "-bax"])

# ---------------------------------------------------------------- bundles
import copy


def bundle_variant(name, fn):
    d = p(f"bundle_{name}")
    shutil.copytree(p("bundle"), d)
    fn(d)
    return d


bundles = {}
bundles["no_policy"] = bundle_variant("np", lambda d: os.remove(os.path.join(d, "policy.json")))
bundles["no_constraint"] = bundle_variant("nc", lambda d: os.remove(os.path.join(d, "constraint.json")))
bundles["no_bundle_json"] = bundle_variant("nb", lambda d: os.remove(os.path.join(d, "bundle.json")))
bundles["trunc_bundle"] = bundle_variant("tb", lambda d: open(os.path.join(d, "bundle.json"), "w").write("{"))
bundles["pol_other"] = bundle_variant("po", lambda d: shutil.copy(p("out-lc-f38.json") if False else pol["centres_short"],
                                                                    os.path.join(d, "policy.json")))
bj = json.load(open(p("bundle/bundle.json")))
print("bundle keys:", list(bj.keys()))
for k in bj:
    bundles[f"bj_miss_{k}"] = bundle_variant(f"bjm_{k}", lambda d, k=k: open(os.path.join(d, "bundle.json"), "w").write(
        json.dumps(edit(bj, [k], KeyError))))
    bundles[f"bj_type_{k}"] = bundle_variant(f"bjt_{k}", lambda d, k=k: open(os.path.join(d, "bundle.json"), "w").write(
        json.dumps(edit(bj, [k], "x"))))
bundles["bj_p"] = bundle_variant("bjp", lambda d: open(os.path.join(d, "bundle.json"), "w").write(
    json.dumps(edit(bj, ["p"], 3))))
bundles["bj_groups_empty"] = bundle_variant("bjg", lambda d: open(os.path.join(d, "bundle.json"), "w").write(
    json.dumps(edit(bj, ["groups"], []))))
bundles["con_group_missing"] = bundle_variant("cgm", lambda d: open(os.path.join(d, "constraint.json"), "w").write(
    open(con["group_missing"]).read()))
bundles["empty_dir"] = bundle_variant("ed", lambda d: [os.remove(os.path.join(d, f)) for f in os.listdir(d)])
for k, d in bundles.items():
    o = p(f"out-bun-{k}")
    case(f"predb/{k}", ["predict", d, p("wipe.npz"), "--out", o + ".npz"], [o + ".npz"])
    case(f"predb-csv-out/{k}", ["predict", d, p("wipe.npz"), "--out", o + ".csv"], [o + ".csv"])
# bundle learnt from a ROS CSV, then states CSVs
must(["learn", ros_files["ros_ok"], "--out", p("rbundle")])
must(["learn", ros_files["ros_ok"], "--state-dependent", "rbf:2", "--out", p("rbfbundle")])
states = {}
states["ok"] = write("st_ok.csv", "x0,x1,x2\n0.1,0.2,0.3\n0.2,0.3,0.4\n")
states["names"] = write("st_names.csv", "field.position0,field.position1,field.position2\n0.1,0.2,0.3\n")
states["wrong_p"] = write("st_p.csv", "x0,x1\n0.1,0.2\n")
states["header_only"] = write("st_h.csv", "x0,x1,x2\n")
states["nan"] = write("st_nan.csv", "x0,x1,x2\n0.1,nan,0.3\n")
states["bom_crlf"] = write("st_bc.csv", "\ufeffx0,x1,x2\r\n0.1,0.2,0.3\r\n")
states["ros"] = ros_files["ros_ok"]
states["empty"] = write("st_e.csv", "")
states["huge"] = write("st_huge.csv", "x0,x1,x2\n1e300,1e300,-1e300\n")
states["npz_1row"] = npz("st_1", {"X": np.array([[0.1, 0.2, 0.3]])})
states["npz_0row"] = npz("st_0", {"X": np.zeros((0, 3))})
states["npz_wrongp"] = npz("st_wp", {"X": np.zeros((2, 4))})
states["npz_1d"] = npz("st_1d", {"X": np.zeros(3)})
states["npz_f32"] = npz("st_f32", {"X": np.array([[0.1, 0.2, 0.3]], dtype=np.float32)})
states["npz_int"] = npz("st_int", {"X": np.array([[1, 2, 3]])})
for b in ["rbundle", "rbfbundle"]:
    for k, f in states.items():
        o = p(f"out-st-{b}-{k}")
        case(f"predb-st/{b}/{k}", ["predict", p(b), f, "--out", o + ".csv"], [o + ".csv"])
        case(f"predb-st-npz/{b}/{k}", ["predict", p(b), f, "--out", o + ".npz"], [o + ".npz"])
case("predb/phi_data_needs_phi", ["predict", p("bundle"), states["npz_1row"], "--out", p("o-pdn.npz")], [p("o-pdn.npz")])

# ---------------------------------------------------------------- options
d = p("wipe.npz")
victim = p("victim.npz")  # the --out == input cases write over this copy, never over wipe.npz
shutil.copy(d, victim)
for name, extra in [("scale0", ["--scale", "0"]), ("scale_neg", ["--scale", "-1"]), ("scale_nan", ["--scale", "NaN"]),
                    ("scale_inf", ["--scale", "inf"]), ("scale_huge", ["--scale", "1e300"]),
                    ("scale_tiny", ["--scale", "1e-300"]),
                    ("var0", ["--centres", write("cen.csv", ",".join(["0"] * P) + "\n"), "--var", "0"]),
                    ("var_neg", ["--centres", p("cen.csv"), "--var", "-1"]),
                    ("var_nan", ["--centres", p("cen.csv"), "--var", "NaN"]),
                    ("var_inf", ["--centres", p("cen.csv"), "--var", "inf"]),
                    ("var_tiny", ["--centres", p("cen.csv"), "--var", "1e-300"]),
                    ("centres_wrong_p", ["--centres", write("cen2.csv", "0,0\n"), "--var", "1"]),
                    ("centres_empty", ["--centres", write("cen3.csv", ""), "--var", "1"]),
                    ("centres_header", ["--centres", write("cen4.csv", ",".join(f"x{i}" for i in range(P)) + "\n" +
                                                                ",".join(["0"] * P) + "\n"), "--var", "1"]),
                    ("centres_nan", ["--centres", write("cen5.csv", ",".join(["nan"] * P) + "\n"), "--var", "1"]),
                    ("centres_far", ["--centres", write("cen6.csv", ",".join(["1e6"] * P) + "\n"), "--var", "1e-6"]),
                    ("initial0", ["--initial-centres", "0"]), ("initial_huge", ["--initial-centres", "100000"]),
                    ("minw_neg", ["--min-weight", "-1"]), ("minw_nan", ["--min-weight", "NaN"]),
                    ("minw_big", ["--min-weight", "2"]), ("rtol_neg", ["--rtol", "-1"]), ("rtol_nan", ["--rtol", "NaN"]),
                    ("rtol_big", ["--rtol", "2"]), ("ridge0", ["--ridge", "0"]), ("ridge_neg", ["--ridge", "-1"]),
                    ("ridge_nan", ["--ridge", "NaN"]), ("ridge_inf", ["--ridge", "inf"]),
                    ("seed_huge", ["--seed", "18446744073709551615"]), ("seed_over", ["--seed", "18446744073709551616"]),
                    ("method_bad", ["--method", "lwxx"]),
                    ("out_missing_dir", ["--out", p("no/such/dir/x.json")]), ("out_is_input", ["--out", victim]),
                    ("out_is_dir", ["--out", p("adir.npz")])]:
    argv = ["learn-policy", d, "--method", "lwcc", "--out", p(f"o-lp-{name}.json")]
    if "--method" in extra:
        argv = ["learn-policy", d, "--out", p(f"o-lp-{name}.json")]
    if "--out" in extra:
        argv = ["learn-policy", victim if extra[1] == victim else d, "--method", "lwcc"]
    outs = [p(f"o-lp-{name}.json")] if "--out" not in extra else ([extra[1]] if "no/such" in extra[1] else [])
    case(f"lp-opt/{name}", argv + extra, outs)
case("lp-opt/true_n_no_N", ["learn-policy", npz_files["no_phi"], "--method", "lwcp", "--true-n", "--out",
                            p("o-tnn.json")], [p("o-tnn.json")])
for name, extra in [("dim0", ["--dim", "0"]), ("dimT", ["--dim", str(T)]), ("dim_huge", ["--dim", "99999"]),
                    ("phi_bad", ["--phi", "foo"]), ("phi_rbf0", ["--phi", "rbf:0"]), ("phi_rbf_neg", ["--phi", "rbf:-1"]),
                    ("phi_rbf_huge", ["--phi", "rbf:10000"]), ("phi_rbf_auto", ["--phi", "rbf:auto"]),
                    ("phi_jac_q9", ["--phi", "jacobian"]), ("phi_axes_q9", ["--phi", "axes"]),
                    ("groups_missing", ["--groups", "42"]), ("groups_bad", ["--groups", "a,b"]),
                    ("groups_empty", ["--groups", ""]), ("groups_dup", ["--groups", "0,0"]),
                    ("method_bad", ["--method", "x"]), ("forced_no_tf", ["--method", "forced"]),
                    ("tf_without_forced", ["--task-features", "constant"]),
                    ("forced_tf_bad", ["--method", "forced", "--task-features", "x"]),
                    ("forced_data_no_phib", ["--method", "forced", "--task-features", "data"]),
                    ("forced_dimT", ["--method", "forced", "--task-features", "constant", "--dim", str(T)]),
                    ("baseline_dimT", ["--method", "baseline", "--dim", str(T)]),
                    ("seed_huge", ["--seed", "18446744073709551615"]),
                    ("out_missing_dir", ["--out", p("no/such/x.json")]), ("out_is_input", ["--out", victim]),
                    ("out_is_dir", ["--out", p("adir.npz")])]:
    argv = ["learn-constraint", victim if victim in extra else d]
    out = p(f"o-lc-{name}.json")
    if "--out" not in extra:
        argv += ["--out", out]
    case(f"lc-opt/{name}", argv + extra, [out] if "--out" not in extra else [])
for name, extra in [("dim0", ["--dim", "0"]), ("dimT", ["--dim", str(T)]), ("dim_huge", ["--dim", "99999"]),
                    ("scale0", ["--scale", "0"]), ("scale_neg", ["--scale", "-1"]), ("scale_nan", ["--scale", "NaN"]),
                    ("scale_inf", ["--scale", "inf"]), ("out_missing_dir", ["--out", p("no/such/b")]),
                    ("out_is_input", ["--out", victim]), ("json_missing_dir", ["--json", p("no/such/r.json")]),
                    ("json_is_input", ["--json", victim]), ("json_is_out", ["--json", p("o-learn-jio")])]:
    argv = ["learn", victim if victim in extra else d]
    out = p(f"o-learn-{name}")
    if "--out" not in extra:
        argv += ["--out", out]
    case(f"learn-opt/{name}", argv + extra, [out] if "--out" not in extra else [])
case("pred/out_missing_dir", ["predict", p("wp.json"), d, "--out", p("no/such/x.npz")], [])
case("pred/out_is_input", ["predict", p("wp.json"), victim, "--out", victim], [])
shutil.copy(p("wp.json"), p("wp-victim.json"))
case("pred/out_is_model", ["predict", p("wp-victim.json"), d, "--out", p("wp-victim.json")], [])
case("predb/out_missing_dir", ["predict", p("bundle"), d, "--out", p("no/such/x.npz")], [])
case("predb/out_is_bundle", ["predict", p("bundle"), d, "--out", p("bundle")], [])
case("eval/json_missing_dir", ["evaluate", p("wp.json"), d, "--json", p("no/such/e.json")], [])
case("eval/json_is_input", ["evaluate", p("wp.json"), victim, "--json", victim], [])

for name, extra in [("noise_neg", ["--noise", "-1"]), ("noise_nan", ["--noise", "NaN"]), ("noise_inf", ["--noise", "inf"]),
                    ("noise_huge", ["--noise", "1e300"]), ("noise_kind", ["--noise-kind", "x"]),
                    ("poses0", ["--poses", "0"]), ("traj0", ["--trajectories", "0"]), ("steps0", ["--steps", "0"]),
                    ("steps1", ["--steps", "1"]), ("constraints0", ["--constraints", "0"]),
                    ("constraints1", ["--constraints", "1"]), ("set_bad", ["--set", "foo"]),
                    ("set_empty", ["--set", ""]), ("set_dup", ["--set", "x,x"]), ("set_all", ["--set", "x,y,z,rx,ry,rz"]),
                    ("set_spaces", ["--set", " x , y "]), ("seed_huge", ["--seed", "18446744073709551615"]),
                    ("recipe_bad", ["--recipe-x"]), ("out_missing_dir", ["--out", p("no/such/s.npz")]),
                    ("out_is_dir", ["--out", p("adir.npz")]), ("poses_huge", ["--poses", "18446744073709551615"]),
                    ("steps_huge", ["--steps", "18446744073709551615"]),
                    ("traj_huge", ["--trajectories", "18446744073709551615"]),
                    ("constraints_huge", ["--constraints", "18446744073709551615"])]:
    for recipe in ["fig-3.8", "table-3.2", "table-3.1"]:
        argv = ["simulate", recipe]
        out = p(f"o-sim-{recipe}-{name}.npz")
        small = [] if any(k in extra for k in ["--poses", "--steps", "--trajectories", "--constraints"]) else []
        if recipe == "fig-3.8" and "--poses" not in extra and "--trajectories" not in extra:
            small = ["--poses", "1", "--trajectories", "1"]
        if recipe == "table-3.1" and "--poses" not in extra:
            small = ["--poses", "10"]
        if recipe == "table-3.2" and "--steps" not in extra:
            small = ["--steps", "10"]
        if "--out" not in extra:
            argv += ["--out", out]
        case(f"sim-opt/{recipe}/{name}", argv + small + extra, [out] if "--out" not in extra else [])

for name, extra in [("steps0", ["--steps", "0"]), ("steps5", ["--steps", "5"]), ("surfaces0", ["--surfaces", "0"]),
                    ("surfaces1", ["--surfaces", "1"]), ("held_out_bad", ["--held-out", "99"]),
                    ("held_out_neg", ["--held-out", "-1"]), ("dim0", ["--dim", "0"]), ("dim_big", ["--dim", "9"]),
                    ("dim_bad", ["--dim", "x"]), ("scale0", ["--scale", "0"]), ("scale_nan", ["--scale", "NaN"]),
                    ("scale_neg", ["--scale", "-1"]), ("noise_neg", ["--noise", "-5"]), ("noise_nan", ["--noise", "NaN"]),
                    ("noise_huge", ["--noise", "1e6"]),
                    ("seed_huge", ["--seed", "18446744073709551615"]), ("out_is_file", ["--out", p("wp.json")]),
                    ("out_missing_parent", ["--out", p("no/such/demo")]), ("surfaces_huge", ["--surfaces", "100000000"])]:
    argv = ["demo", "--no-plots"]
    argv += [] if "--steps" in extra else ["--steps", "20"]
    argv += [] if "--surfaces" in extra else ["--surfaces", "2"]
    out = p(f"o-demo-{name}")
    if "--out" not in extra:
        argv += ["--out", out]
    case(f"demo-opt/{name}", argv + extra, [] if "--out" in extra else [out])

for name, extra in [("trials0", ["fig-3.8", "--trials", "0"]), ("trials0_t31", ["table-3.1", "--trials", "0"]),
                    ("trials0_t32", ["table-3.2", "--trials", "0"]), ("trials0_t33", ["table-3.3", "--trials", "0"]),
                    ("trials0_f36", ["fig-3.6", "--trials", "0"]), ("trials0_all", ["all", "--trials", "0"]),
                    ("policy_trials0", ["fig-3.6", "--trials", "1", "--policy-trials", "0", "--baseline-trials", "0",
                                        "--baseline-samples", "0"]),
                    ("baseline_trials_more", ["fig-3.6", "--trials", "0", "--baseline-trials", "5"]),
                    ("bad", ["fig-9"]), ("json_missing_dir", ["fig-3.8", "--trials", "0", "--json", p("no/such/r.json")]),
                    ("seed_huge", ["fig-3.8", "--trials", "0", "--seed", "18446744073709551615"])]:
    case(f"repro/{name}", ["reproduce"] + extra, [p("no/such/r.json")] if "json" in name else [])

# ---------------------------------------------------------------- run
ok, bad, accepted = 0, [], []


def has_nonfinite(path):
    try:
        if os.path.isdir(path):
            return any(has_nonfinite(os.path.join(path, f)) for f in os.listdir(path) if f.endswith((".json", ".npz", ".csv")))
        if path.endswith(".npz"):
            z = np.load(path)
            return any(np.issubdtype(z[k].dtype, np.floating) and not np.all(np.isfinite(z[k])) for k in z)
        if path.endswith(".json"):
            t = open(path).read()
            return "NaN" in t or "Infinity" in t
        if path.endswith(".csv"):
            cells = open(path).read().lower().replace("\n", ",").split(",")
            return any(c.strip().lstrip("+-") in ("nan", "inf", "infinity") for c in cells)
    except Exception as e:  # noqa
        return True
    return False


sel = [c for c in cases if args.k in c[0]]
print(f"{len(sel)} cases in {W}", flush=True)
for name, argv, outs in sel:
    for o in outs:
        if os.path.isdir(o):
            shutil.rmtree(o)
        elif os.path.exists(o):
            os.remove(o)
    try:
        r = run(argv)
    except subprocess.TimeoutExpired:
        bad.append((name, "TIMEOUT", argv, ""))
        continue
    err = r.stderr.strip("\n")
    lines = [l for l in err.split("\n") if l and not l.startswith("warning:")]
    problems = []
    if r.returncode == 101:
        problems.append("PANIC")
    elif r.returncode < 0:
        problems.append(f"SIGNAL{-r.returncode}")
    elif r.returncode != 0:
        if len(lines) != 1 or not lines[0].startswith("error:"):
            problems.append("MESSAGE")
        left = [o for o in outs if os.path.exists(o)]
        # atomic-write temporaries next to the outputs
        for o in outs:
            dd = os.path.dirname(o) or W
            if os.path.isdir(dd):
                base = os.path.basename(o)
                left += [f for f in os.listdir(dd) if f.startswith("." + base) or (f.startswith(base) and f != base and ".tmp" in f)]
        if left:
            problems.append("LEFTOVER " + " ".join(left))
    else:
        nf = [o for o in outs if os.path.exists(o) and has_nonfinite(o)]
        if nf:
            problems.append("NANOUT")
        accepted.append((name, r.stdout.strip().split("\n")[0][:120]))
    if problems:
        bad.append((name, ",".join(problems), argv, err))
    else:
        ok += 1
    if args.v:
        print(f"[{r.returncode}] {name}: {err[:300]}")

for f in [p("wipe.npz"), victim]:
    if not zipfile.is_zipfile(f):
        bad.append(("integrity", "INPUT OVERWRITTEN", [f], ""))
print(f"\n{ok} fine, {len(bad)} problems")
for name, what, argv, err in bad:
    short = " ".join(a.replace(W + "/", "") for a in argv)
    print(f"--- {what}: {name}\n    $ nullspace {short}\n    " + err.replace("\n", "\n    ")[:1500])
print(f"\naccepted ({len(accepted)}):")
for name, out in accepted:
    print(f"  {name}: {out}")

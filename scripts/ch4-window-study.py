#!/usr/bin/env python3
"""Chapter-4 metrics window study (issue 17, item 3).

For every chapter-4 column of the thesis's Tables 4.1-4.13 (src/thesis.rs), runs our scheme on the column's
scenario with the fault at t_f = 40 s and the metrics window [t_f, t_f + W] for W = 80, 120, 160 s (the
mission is extended to t_f + W; the trajectory up to 120 s is the same in every case), and compares J_x,
J_x~, J_total and t_s with the thesis's values: the median over columns of |log10(ours / thesis)| per
measure, the ratio J_total / (J_x + J_x~) against the thesis's, and how many thesis settling times exceed W
(impossible if the thesis's window were W).

Usage: scripts/ch4-window-study.py [--auvtb PATH] [--out DIR] [--windows 80,120,160]
Needs a release build of auvtb (cargo build --release). Prints a markdown table.
"""
import argparse, json, math, os, re, statistics, subprocess, sys, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MEASURES = ["j_x", "j_xt", "j_x_s", "j_xt_s", "j_u", "j_total", "t_s", "t_s_formation"]
FILES = {
    "LOE5": "ch4-loe5-norecovery.toml", "LOE20": "ch4-loe20-fdi20.toml", "LOE40": "ch4-loe40-fdi7.toml",
    "LOE40_TD2": "ch4-loe40-fdi7-td2.toml", "LOE40_TD6": "ch4-loe40-fdi7-td6.toml",
    "MULTI_24": "ch4-multi-2-4.toml", "MULTI_245": "ch4-multi-2-4-5.toml",
}


def thesis_columns():
    src = open(os.path.join(ROOT, "src/thesis.rs")).read()
    cols = []
    for m in re.finditer(r'id: "(4\.\d+)".*?columns: &\[(.*?)\n        \],', src, re.S):
        table, body = m.group(1), m.group(2)
        for c in re.finditer(r'col\(\s*"([^"]*)",\s*"([^"]*)",\s*(\w+),\s*\[(.*?)\]', body, re.S):
            vals = []
            for v in c.group(4).split(","):
                v = v.strip()
                if not v:
                    continue
                vals.append(float(v[2:-1]) if v.startswith("s(") else None)
            cols.append({"table": table, "label": c.group(1), "scheme": c.group(2),
                         "config": FILES[c.group(3)], "thesis": dict(zip(MEASURES, vals))})
    return cols


def run(auvtb, config, scheme, w, out):
    text = open(os.path.join(ROOT, "configs/thesis", config)).read()
    text = re.sub(r"^duration = .*$", f"duration = {40.0 + w}", text, count=1, flags=re.M)
    text = re.sub(r"^window = .*$", f"window = [40.0, {40.0 + w}]", text, count=1, flags=re.M)
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False, dir=out) as f:
        f.write(text)
    d = os.path.join(out, f"{config[:-5]}-{scheme}-{int(w)}")
    p = subprocess.run([auvtb, "run", "--config", f.name, "--scheme", scheme, "--in-process-direct", "--json",
                        "--out", d], capture_output=True, text=True)
    os.unlink(f.name)
    if p.returncode != 0:
        return None
    m = json.loads(p.stdout)
    return m.get("metrics", m)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--auvtb", default=os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")),
                                                   "release", "auvtb"))
    ap.add_argument("--out", default=tempfile.mkdtemp(prefix="ch4-window-"))
    ap.add_argument("--windows", default="80,120,160")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    windows = [float(x) for x in a.windows.split(",")]
    cols = thesis_columns()
    rows = {}
    for c in cols:
        for w in windows:
            key = (c["config"], c["scheme"], w)
            if key not in rows:
                rows[key] = run(a.auvtb, c["config"], c["scheme"], w, a.out)
    print(f"{len(cols)} thesis columns, {len(rows)} runs, out {a.out}\n")
    print("| window after t_f | median abs log10(ours/thesis): J_x | J_x~ | J_total | t_s | J_total/(J_x+J_x~) ours (median) | thesis (median) | thesis t_s > W | diverged |")
    print("|---|---|---|---|---|---|---|---|---|")
    for w in windows:
        err = {m: [] for m in ["j_x", "j_xt", "j_total", "t_s"]}
        ratio_ours, ratio_thesis, over, diverged = [], [], 0, 0
        for c in cols:
            r = rows[(c["config"], c["scheme"], w)]
            th = c["thesis"]
            if th.get("t_s") is not None and th["t_s"] > w:
                over += 1
            if r is None:
                diverged += 1
                continue
            for m in err:
                o, t = r.get(m), th.get(m)
                if o is not None and t is not None and o > 0 and t > 0:
                    err[m].append(abs(math.log10(o / t)))
            if all(th.get(m) for m in ["j_x", "j_xt", "j_total"]):
                ratio_thesis.append(th["j_total"] / (th["j_x"] + th["j_xt"]))
                ratio_ours.append(r["j_total"] / (r["j_x"] + r["j_xt"]))
        med = lambda v: f"{statistics.median(v):.3f}" if v else "—"
        print(f"| {w:.0f} s | {med(err['j_x'])} | {med(err['j_xt'])} | {med(err['j_total'])} | {med(err['t_s'])} | "
              f"{med(ratio_ours)} | {med(ratio_thesis)} | {over} of {len(cols)} | {diverged} |")
    print("\nPer column (ours at each window; thesis):")
    print("| table | column | scheme | measure | " + " | ".join(f"W={w:.0f}" for w in windows) + " | thesis |")
    print("|---|---|---|---|" + "---|" * (len(windows) + 1))
    for c in cols:
        for m in ["j_x", "j_total", "t_s"]:
            vals = []
            for w in windows:
                r = rows[(c["config"], c["scheme"], w)]
                v = None if r is None else r.get(m)
                vals.append("—" if v is None else f"{v:.3g}")
            t = c["thesis"].get(m)
            print(f"| {c['table']} | {c['label']} | {c['scheme']} | {m} | " + " | ".join(vals) + f" | {'—' if t is None else f'{t:.3g}'} |")


if __name__ == "__main__":
    sys.exit(main())

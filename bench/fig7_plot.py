"""The table and the SVG plot of bench/fig7.sh's measurements (one JSON
object per line: path, distribution, maneuvers, latency_us{p50, p99, ...}).
Plain SVG, no plotting library: log-log axes, one line per path and
distribution, p50 solid and p99 dashed."""
import json
import math
import sys

rows = [json.loads(line) for line in open(sys.argv[1]) if line.strip()]
series = {}
for r in rows:
    series.setdefault((r["path"], r["distribution"]), []).append(r)

with open(sys.argv[2], "w") as md:
    md.write("| path | distribution | maneuvers | p50 (µs) | p99 (µs) | max (µs) |\n|---|---|---:|---:|---:|---:|\n")
    for (path, dist), rs in sorted(series.items()):
        for r in sorted(rs, key=lambda r: r["maneuvers"]):
            l = r["latency_us"]
            md.write(f"| {path} | {dist} | {r['maneuvers']:,} | {l['p50']:.1f} | {l['p99']:.1f} | {l['max']:.1f} |\n")

W, H, L, R, T, B = 760, 480, 70, 190, 30, 50
xs = [r["maneuvers"] for r in rows]
ys = [r["latency_us"][k] for r in rows for k in ("p50", "p99")]
x0, x1 = math.log10(min(xs)), math.log10(max(xs))
y0, y1 = math.floor(math.log10(min(ys))), math.ceil(math.log10(max(ys)))
x1 = max(x1, x0 + 1)
y1 = max(y1, y0 + 1)
px = lambda x: L + (math.log10(x) - x0) / (x1 - x0) * (W - L - R)
py = lambda y: H - B - (math.log10(y) - y0) / (y1 - y0) * (H - T - B)
colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
       f'<rect width="{W}" height="{H}" fill="white"/>',
       f'<text x="{L}" y="18" font-size="14">swoop exact lookup latency against library size (Fig. 7 of the paper)</text>']
for e in range(int(y0), int(y1) + 1):
    y = py(10 ** e)
    out.append(f'<line x1="{L}" y1="{y:.1f}" x2="{W - R}" y2="{y:.1f}" stroke="#ddd"/>')
    out.append(f'<text x="{L - 6}" y="{y + 4:.1f}" text-anchor="end">{10 ** e:g} µs</text>')
for e in range(int(math.floor(x0)), int(math.ceil(x1)) + 1):
    if 10 ** e < min(xs) or 10 ** e > max(xs):
        continue
    x = px(10 ** e)
    out.append(f'<line x1="{x:.1f}" y1="{T}" x2="{x:.1f}" y2="{H - B}" stroke="#ddd"/>')
    out.append(f'<text x="{x:.1f}" y="{H - B + 16}" text-anchor="middle">{10 ** e:,}</text>')
out.append(f'<text x="{(L + W - R) / 2}" y="{H - 10}" text-anchor="middle">maneuvers in the library</text>')
# The paper's budget: one 50 Hz control cycle.
if 20_000 <= 10 ** y1:
    y = py(20_000)
    out.append(f'<line x1="{L}" y1="{y:.1f}" x2="{W - R}" y2="{y:.1f}" stroke="#000" stroke-dasharray="2,3"/>')
    out.append(f'<text x="{W - R - 4}" y="{y - 4:.1f}" text-anchor="end">one 50 Hz cycle (20 ms)</text>')
for i, ((path, dist), rs) in enumerate(sorted(series.items())):
    rs = sorted(rs, key=lambda r: r["maneuvers"])
    c = colours[i % len(colours)]
    for k, dash in (("p50", ""), ("p99", ' stroke-dasharray="6,4"')):
        pts = " ".join(f"{px(r['maneuvers']):.1f},{py(r['latency_us'][k]):.1f}" for r in rs)
        out.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="2"{dash}/>')
    ly = T + 20 + 34 * i
    out.append(f'<line x1="{W - R + 10}" y1="{ly}" x2="{W - R + 30}" y2="{ly}" stroke="{c}" stroke-width="2"/>')
    out.append(f'<text x="{W - R + 36}" y="{ly + 4}">{path}, {dist}</text>')
    out.append(f'<text x="{W - R + 36}" y="{ly + 18}" fill="#666">solid p50, dashed p99</text>')
out.append("</svg>")
open(sys.argv[3], "w").write("\n".join(out) + "\n")

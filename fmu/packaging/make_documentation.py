"""Writes the FMU's documentation/index.html from its modelDescription.xml.

Usage: make_documentation.py modelDescription.xml index.html

The variable table is read from the XML (the single source of the variables), so the
documentation cannot disagree with the FMU it ships in; the law and the sources of the
defaults are fixed text (docs/model.md section 4; Osth, Brolin and Happee 2012).
"""
import html
import sys
import xml.etree.ElementTree as ET

LAW = """
<h2>The control law (docs/model.md &sect;4 in the source repository)</h2>
<p>Inputs: the elbow flexion angle <i>y</i>(t) (0 = full extension, flexion positive) and the
reference <i>r</i>(t). Outputs: the activations of the flexor and extensor groups.</p>
<ol>
<li><b>Neural delay</b>: y<sub>d</sub>(t) = y(t &minus; T<sub>de</sub>). The history is sampled at the
communication points (linear between samples); before it covers t &minus; T<sub>de</sub> the first
received angle is used.</li>
<li><b>PID</b>: e = r &minus; y<sub>d</sub>; u = k<sub>p</sub>&middot;e + k<sub>i</sub>&middot;&int;<sub>0</sub><sup>t</sup> e d&tau;
+ D, with D the derivative term through a first-order low-pass,
D(s) = k<sub>d</sub>&middot;s / (T<sub>f</sub>&middot;s + 1) &middot; e(s). u is the desired elbow moment [N m],
positive flexes.</li>
<li><b>Split to the muscle groups</b> (M<sub>f</sub>, M<sub>e</sub>: summed maximum isometric flexion and
extension moments): u &ge; 0: m<sub>f</sub> = u/M<sub>f</sub>, m<sub>e</sub> = &minus;u/M<sub>e</sub>;
u &lt; 0: m<sub>e</sub> = |u|/M<sub>e</sub>, m<sub>f</sub> = &minus;|u|/M<sub>f</sub>; then
m<sub>f</sub> += c<sub>f</sub>, m<sub>e</sub> += c<sub>e</sub> (co-contraction baseline).</li>
<li><b>Activation dynamics</b>, per group: T<sub>ne</sub>&middot;dN<sub>e</sub>/dt = m &minus; N<sub>e</sub>,
N<sub>e</sub> &isin; [a<sub>min</sub>, 1]; T<sub>na</sub>&middot;dN<sub>a</sub>/dt = N<sub>e</sub> &minus; N<sub>a</sub> with
T<sub>na</sub> = T<sub>naa</sub> while N<sub>e</sub> &gt; N<sub>a</sub> and T<sub>nad</sub> otherwise,
N<sub>a</sub> &isin; [a<sub>min</sub>, 1]. The outputs are N<sub>a,f</sub> and N<sub>a,e</sub>.</li>
<li><b>Initial state</b>: at rest at the reference (zero integral and D state), both chains at the
steady state of their co-contraction input, so a model at its reference does not twitch at t = 0.</li>
</ol>
<p>Numerics: each communication step is cut where the delayed angle has a kink (at the
delay line's samples); between kinks the filters are solved in closed form. Only where an activation
switches between T<sub>naa</sub> and T<sub>nad</sub> or N<sub>e</sub> meets a bound is the stretch refined,
into pieces of at most <code>max_internal_step</code> and then of a tenth and a hundredth of that. So
results hardly depend on the master's step size, which may vary from step to step.</p>
<p><b>Loop gain.</b> For small u both groups move (flexors up by u/M<sub>f</sub>, extensors down by
u/M<sub>e</sub>), so the net moment change is about 2u. With the 34 ms delay and the activation lags, an
inertia driven by ideal torque actuators is unstable with the default gains; a plant needs the
muscles' intrinsic damping (a few N m s/rad) to be held by this controller.</p>
"""

SOURCES = """
<h2>Defaults and their sources</h2>
<ul>
<li>Time constants T<sub>f</sub> 4.4 ms, T<sub>de</sub> 34 ms, T<sub>ne</sub> 35 ms, T<sub>naa</sub> 5 ms,
T<sub>nad</sub> 30 ms and a<sub>min</sub> = 0.005: Table 2 of &Ouml;sth, Brolin &amp; Happee (2012),
<i>Active muscle response using feedback control of a finite element human arm model</i>,
Comput. Methods Biomech. Biomed. Eng.</li>
<li>Gains k<sub>p</sub> 34 N m/rad, k<sub>i</sub> 97 N m/(rad s), k<sub>d</sub> 1.5 N m s/rad: Table 3,
simulation 27 (stepwise applied gravity, deformable forearm, revolute elbow).</li>
<li>M<sub>f</sub> 68.8 N m and M<sub>e</sub> 38.6 N m: the model's calibration targets (maximum isometric
flexion moment at 100&deg;, extension at 90&deg;), paper text.</li>
<li>c<sub>e</sub> = 0.05: paper text (5 % extensor co-contraction); c<sub>f</sub> = c<sub>e</sub>&middot;M<sub>e</sub>/M<sub>f</sub>
&asymp; 0.0281 so that the two co-contraction moments cancel (the paper computed 2.9 % from its own
capacities at 88&deg;).</li>
<li>Reference and initial angle 88&deg;: the paper's initial posture.</li>
<li>max_internal_step 0.1 ms: a fiftieth of the fastest time constant, the first refinement level around a switch (project choice).</li>
</ul>
"""


def main(xml_path, out_path):
    root = ET.parse(xml_path).getroot()
    display = {}
    for unit in root.iter("Unit"):
        for d in unit.iter("DisplayUnit"):
            display[(unit.get("name"), d.get("name"))] = float(d.get("factor", "1"))
    rows = []
    for sv in root.iter("ScalarVariable"):
        real = sv.find("Real")
        unit = real.get("unit", "") if real is not None else ""
        start = real.get("start") if real is not None else None
        shown = "calculated" if start is None else start
        du = real.get("displayUnit") if real is not None else None
        if start is not None and du and (unit, du) in display:
            shown += f" ({float(start) * display[(unit, du)]:.6g} {du})"
        rows.append(
            "<tr>" + "".join(
                f"<td>{html.escape(x)}</td>"
                for x in (sv.get("name"), sv.get("valueReference"), sv.get("causality"),
                          sv.get("variability"), unit, shown, sv.get("description", ""))
            ) + "</tr>"
        )
    cs = root.find("CoSimulation")
    caps = [f"{k} = {v}" for k, v in cs.attrib.items() if k != "modelIdentifier"]
    cats = [f"<li><code>{html.escape(c.get('name'))}</code>: {html.escape(c.get('description', ''))}</li>"
            for c in root.iter("Category")]
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(root.get('modelName'))}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}}
table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:.2em .5em;vertical-align:top}}</style>
</head><body>
<h1>{html.escape(root.get('modelName'))} &mdash; FMI 2.0 co-simulation FMU</h1>
<p>{html.escape(root.get('description', ''))}</p>
<p>GUID <code>{html.escape(root.get('guid'))}</code>, version {html.escape(root.get('version', ''))},
licence {html.escape(root.get('license', ''))}. Capabilities: {html.escape(', '.join(caps))}.</p>
<h2>Variables</h2>
<table><tr><th>name</th><th>value reference</th><th>causality</th><th>variability</th><th>unit</th>
<th>start</th><th>description</th></tr>
{chr(10).join(rows)}
</table>
<p>Gains (variability tunable) may be changed between communication steps; fixed parameters only
before fmi2ExitInitializationMode. Outputs have no direct feedthrough: they are computed in
fmi2DoStep and do not change when inputs are set.</p>
{LAW}
{SOURCES}
<h2>Log categories</h2>
<ul>{''.join(cats)}</ul>
</body></html>
"""
    with open(out_path, "w", encoding="utf-8") as f:
        f.write(page)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: make_documentation.py modelDescription.xml index.html")
    main(sys.argv[1], sys.argv[2])

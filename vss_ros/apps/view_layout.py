"""The Foxglove layout of the live view and of recorded bags (``config/foxglove_layout.json``).

It reads only topics a recording has (``recorder`` defaults) and the view forwards as they are:
``/vsa/estimate``, ``/vsa/joint_states``, ``/vsa/command``, ``/diagnostics``; two user scripts
in the layout derive the 95 % bands (mean -+ 1.96 posterior standard deviations) and the
estimator's contact flag from them, so the same layout shows ``ws://127.0.0.1:PORT`` and an
MCAP bag alike. Panels: Kw, Dw, the wall place and contact, r / q1 / q2, the command, the
diagnostics (bridge, estimator).

``python -m vss_ros.apps.view_layout --write config/foxglove_layout.json`` regenerates it
(the layout is built with ``foxglove.layouts``; test_view checks the file is current).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from vss_ros.estimator.layout import Z95

LAYOUT_FILE = Path(__file__).resolve().parents[2] / 'config' / 'foxglove_layout.json'
TOPICS = ('/vsa/estimate', '/vsa/joint_states', '/vsa/command', '/diagnostics')
BANDS = '/foxglove_script/vsa_bands'
CONTACT = '/foxglove_script/vsa_contact'

BANDS_SCRIPT = f"""// 95 % bands of the estimate: mean -+ {Z95:.15g} posterior standard deviations
import {{ Input }} from "./types";

type Output = {{
  kw: number; kw_low: number; kw_high: number;
  dw: number; dw_low: number; dw_high: number;
  wall_rest: number; wall_rest_low: number; wall_rest_high: number;
  r: number; q1: number; q2: number;
}};

export const inputs = ["/vsa/estimate"];
export const output = "{BANDS}";

const Z95 = {Z95!r};

export default function script(event: Input<"/vsa/estimate">): Output {{
  const m = event.message;
  const mean = (name: string): number => m.position[m.name.indexOf(name)];
  const half = (name: string): number =>
    Z95 * Math.sqrt(Math.max(m.effort[m.name.indexOf(name)], 0));
  const out: Record<string, number> = {{}};
  for (const name of ["kw", "dw", "wall_rest"]) {{
    out[name] = mean(name);
    out[name + "_low"] = mean(name) - half(name);
    out[name + "_high"] = mean(name) + half(name);
  }}
  for (const name of ["r", "q1", "q2"]) {{
    out[name] = mean(name);
  }}
  return out as Output;
}}
"""

CONTACT_SCRIPT = f"""// the estimator's contact flag (its diagnostics, 1 Hz) as 0 / 1
import {{ Input }} from "./types";

type Output = {{ contact: number }};

export const inputs = ["/diagnostics"];
export const output = "{CONTACT}";

export default function script(event: Input<"/diagnostics">): Output | undefined {{
  for (const s of event.message.status) {{
    if (s.name.endsWith("estimator: inputs")) {{
      const kv = s.values.find((v) => v.key === "contact");
      if (kv !== undefined) {{
        return {{ contact: kv.value === "True" ? 1 : 0 }};
      }}
    }}
  }}
  return undefined;
}}
"""


def layout():
    """The layout (``foxglove.layouts.Layout``)."""
    import foxglove.layouts as fl

    def plot(title, series, y_label=None):
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=v, label=label, line_style=style)
                   for v, label, style in series]))

    def banded(name, label):
        return [(f'{BANDS}.{name}', label, 'solid'),
                (f'{BANDS}.{name}_low', f'{label} 95 % low', 'dashed'),
                (f'{BANDS}.{name}_high', f'{label} 95 % high', 'dashed')]

    def split(direction, *panels):
        return fl.SplitContainer(direction=direction,
                                 items=[fl.SplitItem(content=p) for p in panels])
    # joint_states: q1 [m], q2 [rad], r [rad] (bridge_node.JOINTS); command: q1, q2 velocities
    left = split('column',
                 plot('Kw [N/m]', banded('kw', 'Kw')),
                 plot('Dw [N s/m]', banded('dw', 'Dw')),
                 plot('wall place [rad], contact', banded('wall_rest', 'wall place')
                      + [(f'{CONTACT}.contact', 'contact (0 / 1)', 'solid')]))
    right = split('column',
                  plot('r, q2 [rad]', [('/vsa/joint_states.position[2]', 'r', 'solid'),
                                       ('/vsa/joint_states.position[1]', 'q2', 'solid')]),
                  plot('q1 [m]', [('/vsa/joint_states.position[0]', 'q1', 'solid')]),
                  plot('command [m/s, rad/s]',
                       [('/vsa/command.velocity[0]', 'q1 velocity', 'solid'),
                        ('/vsa/command.velocity[1]', 'q2 velocity', 'solid')]),
                  split('row', fl.DiagnosticsSummaryPanel(), fl.DiagnosticsDetailPanel()))
    return fl.Layout(content=split('row', left, right), user_scripts={
        'vsa_bands': fl.UserScript(name='vss_ros: 95 % bands', source_code=BANDS_SCRIPT),
        'vsa_contact': fl.UserScript(name='vss_ros: contact', source_code=CONTACT_SCRIPT)})


def layout_text() -> str:
    """The layout file's text: indented JSON, a final newline."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + '\n'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='view_layout', description=__doc__.split('\n')[0])
    ap.add_argument('--write', type=Path, default=None, help='write it here (else print it)')
    args = ap.parse_args(argv)
    if args.write is None:
        print(layout_text(), end='')
    else:
        args.write.write_text(layout_text())
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""The human report of ``vss analyze --report DIR``: an HTML page with matplotlib PNGs."""
from __future__ import annotations

import html
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def write_report(out_dir, a, j: dict, datas, rig, lines: list[str]) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    step = rig.r_resolution
    figs = []

    # 1. measured vs nominal vs extended output, a 4 s window of each recording
    n = len(a.exps)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.6 * n), squeeze=False)
    for ax, e, sn, se in zip(axes[:, 0], a.exps, a.nominal.simulated, a.extended.simulated):
        w = (e.t >= 10.0) & (e.t < 14.0) if e.t[-1] > 14.0 else e.use
        ax.plot(e.t[w], e.r[w], 'k.', ms=2, label='measured r')
        ax.plot(e.t[w], sn[w], 'C3', lw=1, label='nominal model')
        ax.plot(e.t[w], se[w], 'C0--', lw=1, label=f'extended ({a.extended.cause})')
        ax.set_title(f'{Path(e.name).name}: Kvsa {e.kvsa:.0f} Nm/rad', fontsize=9)
        ax.set_ylabel('r [rad]')
        ax.legend(fontsize=7, loc='upper right')
    axes[-1, 0].set_xlabel('t [s]')
    figs.append(('Measured output against the nominal and the extended model',
                 _save(fig, out / 'output.png')))

    # 2. residuals in encoder steps
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.2 * n), squeeze=False)
    for ax, e, rn, re_ in zip(axes[:, 0], a.exps, a.nominal.residuals, a.extended.residuals):
        ax.plot(e.t[e.use], rn[e.use] / step, 'C3', lw=0.6, label='nominal')
        ax.plot(e.t[e.use], re_[e.use] / step, 'C0', lw=0.6, alpha=0.8, label='extended')
        ax.axhspan(-0.5, 0.5, color='0.9', zorder=0)
        ax.set_ylabel('residual [steps]')
        ax.legend(fontsize=7, loc='upper right')
    axes[-1, 0].set_xlabel('t [s]  (grey: +- half an encoder step)')
    figs.append(('Output residuals', _save(fig, out / 'residuals.png')))

    # 3. candidate ranking
    fig, ax = plt.subplots(figsize=(7, 3))
    names = ['nominal'] + [c['cause'] for c in j['candidates']]
    ratios = [j['nominal_heldout_mse_ratio']] + [c['heldout_mse_ratio'] for c in j['candidates']]
    ax.barh(names[::-1], ratios[::-1], color=['C0'] * (len(names) - 1) + ['C3'])
    ax.axvline(1.0, color='k', lw=0.8)
    ax.set_xlabel('held-out output MSE / quantisation floor (1 = only encoder noise left)')
    figs.append(('Candidate causes, ranked on held-out data', _save(fig, out / 'ranking.png')))

    # 4. Kw against Kvsa, nominal vs extended estimator
    if a.kw_nominal:
        fig, ax = plt.subplots(figsize=(6, 3.2))
        ax.plot(a.kvsa, a.kw_nominal, 'o-', color='C3', label='nominal estimator')
        ax.plot(a.kvsa, a.kw_extended, 's--', color='C0', label='extended estimator')
        if a.kw_simulated:
            ax.plot(a.kvsa, a.kw_simulated, '^:', color='0.4',
                    label='nominal estimator on the nominal simulation')
        if a.wall_stiffness is not None:
            for i, kw in enumerate(sorted(set(a.wall_stiffness))):
                ax.axhline(kw, color='k', lw=0.8, label='truth' if i == 0 else None)
        ax.set_xlabel('Kvsa [Nm/rad]')
        ax.set_ylabel('Kw estimate [N/m]')
        ax.legend(fontsize=8)
        figs.append(('Wall stiffness estimate against the actuator stiffness',
                     _save(fig, out / 'kw_vs_kvsa.png')))

    rows = ''.join(
        f'<tr><td>{html.escape(c["cause"])}</td><td>{html.escape(str(c["parameters"]))}</td>'
        f'<td>{c["heldout_mse_ratio"]:.3f}</td><td>{c["lr_statistic"]:.1f}</td>'
        f'<td>{c["score"]:.3f}</td></tr>' for c in j['candidates'])
    body = '\n'.join(f'<p>{html.escape(line)}</p>' for line in lines)
    images = '\n'.join(f'<h2>{html.escape(title)}</h2><img src="{name}" alt="{title}">'
                       for title, name in figs)
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>vss analyze</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 8px}}</style>
</head><body>
<h1>What the simulation gets wrong</h1>
{body}
<h2>Candidates</h2>
<table><tr><th>cause</th><th>fitted parameters</th><th>held-out MSE / floor</th>
<th>likelihood ratio</th><th>weight</th></tr>{rows}</table>
<p>Effective samples (autocorrelation-corrected): {j['effective_samples']:.0f}.
Recordings: {', '.join(html.escape(str(d.path)) for d in datas)}.</p>
{images}
</body></html>
"""
    path = out / 'index.html'
    path.write_text(page)
    return path

"""The human report of ``vss analyze --report DIR``: ``DIR/index.html`` and its PNG plots.

Top to bottom the page shows the cause with its confidence, its parameters and the gain
(the output residual's RMS nominal -> extended in encoder steps, the wall stiffness error);
the output residual in encoder steps, nominal against extended (its RMS in a moving window
for each recording and its distribution: a correct model leaves only the encoder's
quantisation, 1/sqrt(12) of a step RMS); the residual the chosen cause and its closest rival
leave, side by side, with whether the recordings tell them apart and the recording that
would; every fitted parameter with its unit and 95 %
interval; the candidate causes; the wall stiffness estimated against Kvsa; a window of the
measured output against both models. Plain HTML5 and CSS: no script, nothing loaded from
elsewhere, the images are files next to ``index.html``.
"""
from __future__ import annotations

import html
import math
from pathlib import Path

import matplotlib
import numpy as np

from vss_ros.analysis.analyze import MIN_GAIN, MIN_LR
from vss_ros.analysis.output_error import off_value, param_specs
from vss_ros.effects import cause_spec, is_rig_cause

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

WINDOW = 1.0          # [s] moving window of the residual's RMS
NOMINAL, EXTENDED = '#c0392b', '#2471a3'   # the two models' colours on every plot
FLOOR_RMS = 1.0 / math.sqrt(12.0)          # [steps] RMS of the quantisation error alone
OFF_TOLERANCE = 1e-6  # of a parameter's search range: this close to "off" is not found


def unit(cause: str) -> str:
    """The catalogue's unit of a cause's parameter ('' for a plain number)."""
    u = cause_spec(cause).unit
    return '' if u == '-' else u


def cause_name(cause: str) -> str:
    """A cause as the page writes it: ``belt damping``, ``rig.belt_stiffness``."""
    return cause if is_rig_cause(cause) else cause.replace('_', ' ')


def decimals(x: float, digits: int = 3) -> int:
    """Decimal places that keep ``digits`` significant figures of ``x`` (may be < 0)."""
    if x == 0.0 or not math.isfinite(x):
        return 0
    return digits - 1 - math.floor(math.log10(abs(x)))


def rounded(x: float, places: int) -> str:
    """``x`` rounded to ``places`` decimals (negative: to tens, hundreds, ...)."""
    if places < 0:
        q = 10.0 ** -places
        return f'{round(x / q) * q:.0f}'
    return f'{x:.{places}f}'


def significant(x: float, zero_below: float, max_places: int = 6) -> str:
    """``x`` to 3 significant figures (at most ``max_places`` decimals); '0' for
    ``|x| <= zero_below`` (a fit that ended at its bound 0 leaves noise digits there)."""
    if abs(x) <= zero_below:
        return '0'
    return rounded(x, min(decimals(x), max_places))


def interval_places(low: float, high: float) -> int | None:
    """Decimal places an interval supports: its half width's leading digit (two digits when
    that digit is 1); None for an empty interval."""
    half = 0.5 * (high - low)
    if not half > 0.0:
        return None
    places = -math.floor(math.log10(half))
    return places + 1 if rounded(half, places).lstrip('0.').startswith('1') else places


def is_off(cause: str, value: float, ranges: dict) -> bool:
    """A fitted value at the cause's "off" end of its search range (a friction torque of
    7e-11 Nm, a saturation limit at the largest deflection seen): the cause is not found."""
    off = off_value(cause)
    if math.isnan(off):
        return False
    spec = ranges.get(cause)
    span = (spec.high - spec.low) if spec is not None else 1.0
    tol = OFF_TOLERANCE * span
    if math.isinf(off):
        return spec is not None and value >= spec.high - tol
    return abs(value - off) <= tol


def parameter_parts(cause: str, value: float | None, interval=None,
                    ranges=None) -> tuple[str, str, str]:
    """(key, value with unit, interval or status) of a cause's fitted parameter, e.g.
    ('width', '0.0099 rad', '[0.0095, 0.0104]'): rounded to what the interval supports (else
    3 significant figures); a value at the cause's "off" reads as that value, 'not found'."""
    key = cause_spec(cause).key
    u = unit(cause)
    if value is None:
        return key, '-', 'not fitted'
    if is_off(cause, value, ranges or {}):
        off = off_value(cause)
        return key, ('∞' if math.isinf(off) else f'{off:g}') + (f' {u}' if u else ''), \
            'not found'
    places = interval_places(*interval) if interval is not None else None
    note = ''
    if places is None:
        places = decimals(value)
    else:
        note = f'[{rounded(interval[0], places)}, {rounded(interval[1], places)}]'
    return key, rounded(value, places) + (f' {u}' if u else ''), note


def parameter_text(cause: str, value: float | None, interval=None, ranges=None) -> str:
    """``width = 0.0099 rad [0.0095, 0.0104]``, ``torque = 0 Nm (not found)``."""
    key, text, note = parameter_parts(cause, value, interval, ranges)
    if note.startswith('['):
        return f'{key} = {text} {note}'
    return f'{key} = {text}' + (f' ({note})' if note else '')


def moving_rms(res: np.ndarray, use: np.ndarray, n: int) -> np.ndarray:
    """RMS of ``res`` over the ``use`` samples in a centred window of ``n`` samples (NaN
    where less than half the window is usable)."""
    x = np.where(use, res, 0.0) ** 2
    k = np.ones(n)
    s = np.convolve(x, k, 'same')
    c = np.convolve(use.astype(np.float64), k, 'same')
    out = np.full(res.shape, np.nan)
    ok = c >= 0.5 * n
    out[ok] = np.sqrt(s[ok] / c[ok])
    return out


def _save(fig, path: Path) -> str:
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name


def _label(e) -> str:
    return f'{Path(e.name).name} (Kvsa {e.kvsa:.0f} Nm/rad)'


def residual_figure(a, rig, path: Path) -> tuple[str, str]:
    """The residual in encoder steps, nominal against extended: its RMS in a moving window
    for each recording (left) and its distribution over all recordings (right)."""
    step = rig.r_resolution
    n = max(1, int(round(WINDOW / rig.ts)))
    rows = len(a.exps)
    models = [('nominal model', NOMINAL, a.nominal.residuals)]
    if a.extended is not a.nominal:
        models.append((f'extended model ({a.extended.cause})', EXTENDED, a.extended.residuals))
    steps = [[r / step for r in res] for _, _, res in models]
    windowed = [[moving_rms(r, e.use, n) for e, r in zip(a.exps, m)] for m in steps]
    top = max(float(np.nanmax(c)) for m in windowed for c in m)
    fig = plt.figure(figsize=(9.6, 1.3 + 1.5 * rows), layout='constrained')
    grid = fig.add_gridspec(rows, 3)
    axes = []
    for i, e in enumerate(a.exps):
        ax = fig.add_subplot(grid[i, :2], sharex=axes[0] if axes else None)
        axes.append(ax)
        ax.axhline(FLOOR_RMS, color='0.2', lw=1.0, ls='--',
                   label='encoder quantisation alone (1/√12 step)')
        rms = []
        for (label, colour, _), m, w in zip(models, steps, windowed):
            ax.plot(e.t, w[i], color=colour, lw=1.6, label=label)
            rms.append(math.sqrt(float(np.mean(m[i][e.use] ** 2))))
        ax.set_ylim(0.0, 1.2 * top)
        ax.set_xlim(0.0, float(e.t[-1]))
        ax.set_title(f'{_label(e)}: RMS ' + ' → '.join(f'{r:.2f}' for r in rms) + ' steps',
                     fontsize=9, loc='left')
        ax.set_ylabel('RMS [steps]', fontsize=9)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
        if i < rows - 1:
            ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel(f't [s]   (RMS over a {WINDOW:g} s moving window)', fontsize=9)
    handles, labels = axes[0].get_legend_handles_labels()
    order = list(range(1, len(handles))) + [0]
    fig.legend([handles[k] for k in order], [labels[k] for k in order],
               loc='outside lower center', ncols=3, fontsize=9, frameon=False)

    hx = fig.add_subplot(grid[:, 2])
    pools = [np.concatenate([r[e.use] for e, r in zip(a.exps, m)]) for m in steps]
    lim = max(1.0, float(np.ceil(2.0 * max(np.percentile(np.abs(p), 99.5) for p in pools))
                         / 2.0))
    bins = np.arange(-lim, lim + 1e-9, 0.1)
    hx.axvspan(-0.5, 0.5, color='0.92', zorder=0, label='within half a step')
    for (label, colour, _), pool in zip(models, pools):
        hx.hist(pool, bins=bins, weights=np.full(pool.size, 100.0 / pool.size),
                histtype='stepfilled', color=colour, alpha=0.35, edgecolor=colour, lw=1.2,
                label=label.replace(' model', ''))
    hx.set_xlim(-lim, lim)
    hx.set_ylim(0.0, 1.3 * hx.get_ylim()[1])   # room for the legend above the bars
    hx.set_title('Distribution, all recordings', fontsize=9, loc='left')
    hx.set_xlabel('residual: measured − simulated r [steps]', fontsize=9)
    hx.set_ylabel('samples [% per 0.1 step]', fontsize=9)
    hx.tick_params(labelsize=8)
    hx.legend(fontsize=8, loc='upper right', frameon=False)
    fig.suptitle('Output residual in encoder steps: nominal against extended model',
                 fontsize=11, fontweight='bold')
    rms = [math.sqrt(float(np.mean(p ** 2))) for p in pools]
    alt = (f'Output residual in encoder steps for each recording, as its RMS in a '
           f'{WINDOW:g} s moving window and as a histogram: '
           + ', '.join(f'{label} {r:.2f} steps RMS' for (label, _, _), r in zip(models, rms))
           + f'; the encoder quantisation alone gives {FLOOR_RMS:.2f}.')
    return _save(fig, path), alt


def rival_figure(a, rig, path: Path) -> tuple[str, str]:
    """The residual the chosen cause leaves (left) and its closest rival's (right), in
    encoder steps as the RMS in a moving window, on one scale for each recording."""
    step = rig.r_resolution
    n = max(1, int(round(WINDOW / rig.ts)))
    rows = len(a.exps)
    models = [(f'chosen: {cause_name(a.extended.cause)}', EXTENDED, a.extended),
              (f'closest rival: {cause_name(a.rival.cause)}', NOMINAL, a.rival)]
    windowed = [[moving_rms(r / step, e.use, n) for e, r in zip(a.exps, f.residuals)]
                for _, _, f in models]
    top = max(float(np.nanmax(c)) for m in windowed for c in m)
    fig, axes = plt.subplots(rows, 2, figsize=(9.6, 1.0 + 1.5 * rows), squeeze=False,
                             sharex=True, sharey=True, layout='constrained')
    totals = []
    for col, ((label, colour, fit), w) in enumerate(zip(models, windowed)):
        pool = np.concatenate([(r / step)[e.use] for e, r in zip(a.exps, fit.residuals)])
        totals.append(math.sqrt(float(np.mean(pool ** 2))))
        for i, e in enumerate(a.exps):
            ax = axes[i, col]
            ax.axhline(FLOOR_RMS, color='0.2', lw=1.0, ls='--')
            ax.plot(e.t, w[i], color=colour, lw=1.4)
            rms = math.sqrt(float(np.mean((fit.residuals[i] / step)[e.use] ** 2)))
            ax.set_title(f'{label}, {_label(e)}: {rms:.3f} steps', fontsize=8, loc='left')
            ax.set_ylim(0.0, 1.2 * top)
            ax.tick_params(labelsize=8)
            ax.grid(alpha=0.3)
        axes[-1, col].set_xlabel('t [s]', fontsize=9)
    for i in range(rows):
        axes[i, 0].set_ylabel('RMS [steps]', fontsize=9)
    fig.suptitle('Residual left by the chosen cause and by its closest rival '
                 '(dashed: the encoder alone)', fontsize=10, fontweight='bold')
    alt = (f'Output residual in encoder steps, {WINDOW:g} s moving RMS, side by side: '
           f'{models[0][0]} leaves {totals[0]:.3f} steps RMS, {models[1][0]} '
           f'{totals[1]:.3f}; the encoder quantisation alone gives {FLOOR_RMS:.2f}.')
    return _save(fig, path), alt


def _rival_section(a, rig, out: Path) -> str:
    """The chosen cause against its closest rival: the residual each leaves side by side,
    whether the recordings tell them apart, and the recording that would."""
    if a.rival is None or a.cause in ('none', 'unexplained'):
        return ''
    mse = {c['fit'].cause: c['fit'].mse_test for c in a.candidates}
    chosen, rival = a.extended.cause, a.rival.cause
    ratio = ', '.join(f'{cause_name(c)} {mse[c] / a.floor:.3f}' for c in (chosen, rival))
    if a.indistinguishable:
        verdict = (f'<p class="notes"><strong>The recordings do not decide:</strong> '
                   f'{html.escape(a.next_experiment)}.</p>')
    else:
        verdict = (f'<p class="meta">The recordings tell them apart: {html.escape(rival)} '
                   'leaves clearly more of the output unexplained on the held-out blocks.'
                   '</p>')
    corr = a.correlations.get(rival)
    corr_text = (f'; the two change the simulated output with a correlation of {corr:.2f}'
                 if corr is not None else '')
    fig = _figure('The chosen cause against its closest rival',
                  *rival_figure(a, rig, out / 'rival.png'))
    return (fig + f'<p class="meta">Held-out error, times the quantisation floor: '
            f'{html.escape(ratio)}{html.escape(corr_text)}.</p>' + verdict)


def output_figure(a, path: Path) -> tuple[str, str]:
    """A 4 s window of each recording: measured output against the two models."""
    n = len(a.exps)
    fig, axes = plt.subplots(n, 1, figsize=(9.6, 0.6 + 2.0 * n), squeeze=False,
                             sharex=True, layout='constrained')
    both = a.extended is not a.nominal
    for ax, e, sn, se in zip(axes[:, 0], a.exps, a.nominal.simulated, a.extended.simulated):
        w = (e.t >= 10.0) & (e.t < 14.0) if e.t[-1] > 14.0 else e.use
        ax.plot(e.t[w], e.r[w], 'k.', ms=2, label='measured r (encoder)')
        ax.plot(e.t[w], sn[w], color=NOMINAL, lw=1.2, label='nominal model')
        if both:
            ax.plot(e.t[w], se[w], color=EXTENDED, lw=1.2, ls='--',
                    label=f'extended model ({a.extended.cause})')
        ax.set_title(_label(e), fontsize=9, loc='left')
        ax.set_ylabel('r [rad]', fontsize=9)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc='outside upper center', ncols=3,
               fontsize=9, frameon=False)
    axes[-1, 0].set_xlabel('t [s]', fontsize=9)
    alt = ('Measured output angle r against the nominal' + (' and the extended' if both else '')
           + ' model in a 4 s window of each recording.')
    return _save(fig, path), alt


def kw_figure(a, path: Path) -> tuple[str, str]:
    """The estimator's wall stiffness against Kvsa, nominal and extended."""
    fig, ax = plt.subplots(figsize=(7.2, 3.6), layout='constrained')
    if a.wall_stiffness is not None:
        for i, kw in enumerate(sorted(set(a.wall_stiffness))):
            ax.axhline(kw, color='k', lw=0.8, label='truth (given)' if i == 0 else None)
    ax.plot(a.kvsa, a.kw_nominal, 'o-', color=NOMINAL, label='nominal estimator')
    ax.plot(a.kvsa, a.kw_extended, 's--', color=EXTENDED, label='extended estimator')
    if a.kw_simulated:
        ax.plot(a.kvsa, a.kw_simulated, '^:', color='0.45',
                label='nominal estimator on the nominal simulation')
    values = [*a.kw_nominal, *a.kw_extended, *a.kw_simulated, *(a.wall_stiffness or [])]
    pad = 0.1 * (max(values) - min(values)) or 0.05 * max(values)
    ax.set_ylim(min(values) - pad, max(values) + pad)
    ax.set_xlabel('Kvsa [Nm/rad]')
    ax.set_ylabel('Kw estimate [N/m]')
    ax.set_title('Wall stiffness estimate against the actuator stiffness', fontsize=10,
                 loc='left')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='best')
    nominal = ', '.join(f'{k:.0f}' for k in a.kw_nominal)
    extended = ', '.join(f'{k:.0f}' for k in a.kw_extended)
    kvsa = ', '.join(f'{k:.0f}' for k in a.kvsa)
    alt = (f'Wall stiffness estimate against Kvsa {kvsa} Nm/rad: nominal estimator '
           f'{nominal} N/m, extended estimator {extended} N/m.')
    return _save(fig, path), alt


STYLE = """
body { font-family: system-ui, sans-serif; color: #222; max-width: 62rem; margin: 1.5rem auto;
  padding: 0 1rem; line-height: 1.4; }
h1 { font-size: 1.6rem; margin: 0 0 .8rem; }
h2 { font-size: 1.15rem; margin: 1.6rem 0 .5rem; }
.cards { display: flex; flex-wrap: wrap; gap: .8rem; }
.card { flex: 1 1 12rem; border: 1px solid #d5d8dc; border-radius: 6px; padding: .6rem .9rem;
  background: #f8f9f9; }
.card .label { font-size: .8rem; text-transform: uppercase; color: #666; }
.card .value { font-size: 1.35rem; font-weight: 600; white-space: nowrap; }
.card .note { font-size: .85rem; color: #555; }
.meta, .notes { color: #444; font-size: .9rem; }
.notes { border-left: 3px solid #d4ac0d; padding-left: .6rem; }
figure { margin: 0; }
img { max-width: 100%; height: auto; display: block; }
table { border-collapse: collapse; width: 100%; font-size: .92rem; }
th, td { border-bottom: 1px solid #e1e4e6; padding: .3rem .6rem; text-align: left; }
th { background: #f2f3f4; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.rms { position: relative; min-width: 12rem; }
td.rms span { position: absolute; left: 0; top: 25%; height: 50%; z-index: -1;
  background: #d6e4f0; }
tr.best td { font-weight: 600; }
tr.weak td, tr.reference td { color: #888; }
tr.reference td { font-style: italic; }
details { margin-top: 1.5rem; color: #555; }
"""


def _title(a) -> str:
    if a.cause == 'none':
        return 'Nothing: the nominal model explains the recordings'
    if a.cause == 'unexplained':
        return 'A discrepancy no catalogued cause explains'
    return f'What the simulation gets wrong: {cause_name(a.cause)}'


def _card(label: str, value: str, note: str) -> str:
    return (f'<div class="card"><div class="label">{html.escape(label)}</div>'
            f'<div class="value">{html.escape(value)}</div>'
            f'<div class="note">{html.escape(note)}</div></div>')


def _percent(x: float | None) -> str:
    return 'n/a' if x is None else f'{100.0 * x:.1f} %'


def _cards(a, j: dict, ranges: dict, step: float) -> str:
    """The header's boxes: cause and confidence, its parameter, the two gains."""
    cards = [_card('cause', cause_name(a.cause), f'confidence {a.confidence:.2f}')]
    if a.cause not in ('none', 'unexplained') and a.extended.value is not None:
        key, value, note = parameter_parts(a.cause, a.extended.value,
                                           a.intervals.get(a.cause), ranges)
        cards.append(_card(key, value, f'95 % interval {note}' if note.startswith('[')
                           else note or 'no interval'))
    nom, ext = (j['residual_rms'][k] / step for k in ('nominal', 'extended'))
    gain = j['gain']
    if a.extended is a.nominal:
        cards.append(_card('output residual RMS', f'{nom:.2f} steps',
                           f'the nominal model; the encoder alone: {FLOOR_RMS:.2f}'))
    else:
        other = 'extended' if a.cause != 'unexplained' else 'best candidate'
        cards.append(_card('output residual RMS', f'{nom:.2f} → {ext:.2f} steps',
                           f'nominal → {other}, {100.0 * gain["residual_rms_reduction"]:.0f} '
                           f'% lower; the encoder alone: {FLOOR_RMS:.2f}'))
    if gain['kw_error_nominal'] is not None:
        cards.append(_card('wall stiffness error', f'{_percent(gain["kw_error_nominal"])} → '
                           f'{_percent(gain["kw_error_extended"])}',
                           'nominal → extended estimator'))
    return '\n'.join(cards)


def _fitted(a, ranges: dict) -> str:
    """The extended model's parameters (causes with intervals, the walls) as list items."""
    items = [f'{cause_name(c)}: {parameter_text(c, v, a.intervals.get(c), ranges)}'
             for c, v in (a.extended.mix.items() if a.extended is not a.nominal else ())]
    walls = sorted(set(a.walls))
    given = ' (given)' if a.wall_stiffness is not None else ''
    for kw, dw in walls:
        who = '' if len(walls) == 1 else ' (' + ', '.join(
            Path(e.name).name for e, w in zip(a.exps, a.walls) if w == (kw, dw)) + ')'
        items.append(f'wall{who}: Kw = {significant(kw, 1e-2, 1)} N/m{given}, '
                     f'Dw = {significant(dw, 1e-5)} N s/m')
    return '\n'.join(f'<li>{html.escape(i)}</li>' for i in items)


def _candidates(a, j: dict, ranges: dict, step: float) -> str:
    """Table rows: the candidates best first, then the nominal model and the quantisation
    floor for scale; a bar behind each held-out RMS."""
    nominal = math.sqrt(j['nominal_heldout_mse_ratio'] * a.floor)
    entries = []
    for c, raw in zip(j['candidates'], a.candidates):
        fit = raw['fit']
        if fit.failed:
            entries.append((cause_name(fit.cause), f'fit failed: {fit.failed}', None, '-',
                            'weak'))
            continue
        if not ((raw['lr'] or 0.0) > MIN_LR and raw['gain'] > MIN_GAIN):
            cls = 'weak'
        else:
            cls = 'best' if fit.cause == a.cause else ''
        entries.append((cause_name(fit.cause),
                        parameter_text(fit.cause, fit.value, None, ranges),
                        c['residual_rms'] / step, f'{c["score"]:.2f}', cls))
    entries.append(('nominal model (no cause)', '-', nominal, '-', 'reference'))
    entries.append(('encoder quantisation alone', '-', FLOOR_RMS, '-', 'reference'))
    scale = max(e[2] for e in entries if e[2] is not None)
    return '\n'.join(
        f'<tr{f" class={cls!r}" if cls else ""}><td>{html.escape(name)}</td>'
        f'<td>{html.escape(params)}</td>' + (
            '<td class="num">-</td>' if rms is None else
            f'<td class="num rms"><span style="width:{100.0 * rms / scale:.0f}%"></span>'
            f'{rms:.3f}</td>') + f'<td class="num">{score}</td></tr>'
        for name, params, rms, score, cls in entries)


def _figure(title: str, name: str, alt: str) -> str:
    return (f'<figure><h2>{html.escape(title)}</h2>'
            f'<img src="{html.escape(name)}" alt="{html.escape(alt)}"></figure>')


def write_report(out_dir, a, j: dict, datas, rig, lines: list[str]) -> Path:
    """Write ``out_dir/index.html`` and its PNGs for the analysis ``a`` (its JSON ``j``);
    ``lines``: the summary ``vss analyze`` prints, kept folded at the end of the page."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    step = rig.r_resolution
    ranges = param_specs(rig, a.exps)
    residuals = _figure('The residual: what each model leaves of the measured output',
                        *residual_figure(a, rig, out / 'residuals.png'))
    residuals += _rival_section(a, rig, out)
    later = []
    if a.kw_nominal:
        later.append(_figure('Wall stiffness estimated against the actuator stiffness',
                             *kw_figure(a, out / 'kw_vs_kvsa.png')))
    later.append(_figure('Measured output against both models',
                         *output_figure(a, out / 'output.png')))
    fitted_title = {'none': 'Fitted parameters of the nominal model',
                    'unexplained': 'Fitted parameters of the best candidate (it does not '
                                   'explain the discrepancy)'}.get(
        a.cause, 'Fitted parameters of the extended model')
    bits = rig.output_encoder_bits
    kvsa = ', '.join(f'{k:.0f}' for k in a.kvsa)
    durations = ', '.join(f'{e.t[-1]:.0f}' for e in a.exps)
    notes = '\n'.join(f'<p class="notes">{html.escape(n)}</p>' for n in a.notes)
    recordings = ', '.join(html.escape(str(d.path)) for d in datas)
    page = f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>vss analyze: {html.escape(a.cause)}</title>
<link rel="icon" href="data:,">
<style>{STYLE}</style>
</head>
<body>
<header>
<h1>{html.escape(_title(a))}</h1>
<div class="cards">
{_cards(a, j, ranges, step)}
</div>
<p class="meta">{len(a.exps)} recordings ({durations} s) at Kvsa {kvsa} Nm/rad; output
encoder {bits} bit: one step = 2π/2<sup>{bits}</sup> = {step:.3g} rad.</p>
{notes}
</header>
<main>
{residuals}
<h2>{html.escape(fitted_title)}</h2>
<ul>
{_fitted(a, ranges)}
</ul>
<p class="meta">Intervals: 95 %, from the residual's sensitivity to each parameter and its
effective sample size (the residual's samples are correlated).</p>
<h2>Candidate causes, best first</h2>
<table>
<thead><tr><th>cause</th><th>fitted parameter</th><th>held-out residual RMS [steps]</th>
<th>weight</th></tr></thead>
<tbody>
{_candidates(a, j, ranges, step)}
</tbody>
</table>
<p class="meta">Each cause is fitted with the wall on alternate 2 s blocks and scored on the
others; weight: the cause's share of the held-out likelihood. Grey: no significant
improvement over the nominal model (likelihood ratio at most {MIN_LR:g}, or the held-out
error less than {100 * MIN_GAIN:.0f} % lower).</p>
{''.join(later)}
<details><summary>What <code>vss analyze</code> printed</summary>
<pre>{html.escape(chr(10).join(lines))}</pre>
<p>Recordings: {recordings}.</p>
</details>
</main>
</body>
</html>
"""
    path = out / 'index.html'
    path.write_text(page, encoding='utf-8')
    return path

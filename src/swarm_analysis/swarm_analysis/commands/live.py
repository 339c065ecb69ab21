"""`swarm-analysis live-summary` and `live-vs-batch`: live trials (scripts/run_experiment.sh).

    swarm-analysis live-summary DIR [--json]
        per strategy: decision time (mean, median, std, p90), accuracy, undecided and correct
        fractions of the live trials below DIR; writes DIR/summary.json and DIR/records.csv.
    swarm-analysis live-vs-batch DIR [--json] [--out FILE.md]
        runs the batch engine on the same seeds and parameters as every live trial below DIR
        (trial 0 of each seed) and compares the decision times: two-sample KS test per
        strategy, means with standard errors.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
from scipy import stats

from swarm_analysis.commands.progress import progress
from swarm_analysis.core.experiments import summarize
from swarm_analysis.core.live import batch_twin, load_live_results


def by_strategy(records: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in records:
        out.setdefault(r['strategy'], []).append(r)
    return out


def run_summary(args) -> int:
    records = load_live_results(args.dir)
    summary = {s: summarize(recs) for s, recs in by_strategy(records).items()}
    root = Path(args.dir)
    (root / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    keys = [k for k in records[0] if k != 'lost_robots']
    with open(root / 'records.csv', 'w', newline='') as fh:
        w = csv.DictWriter(fh, fieldnames=keys + ['lost_robots'])
        w.writeheader()
        for r in records:
            w.writerow({**{k: r[k] for k in keys},
                        'lost_robots': ' '.join(map(str, r['lost_robots']))})
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for s, v in summary.items():
            d = v['decision_time']
            print(f"{s:9s} trials {v['trials']:3d}  decision time {d['mean']:8.1f} s "
                  f"(median {d['median']:.1f}, sd {d['std']:.1f})  accuracy "
                  f"{v['accuracy']['mean']:.4f}  undecided {v['undecided_fraction']:.2f}")
    return 0


def compare_live_batch(records: list[dict], twins: list[dict]) -> dict:
    """KS test and means of live vs batch decision times, per strategy."""
    out = {}
    for s, recs in by_strategy(records).items():
        idx = [i for i, r in enumerate(records) if r['strategy'] == s]
        live = np.array([records[i]['decision_time'] for i in idx], dtype=float)
        batch = np.array([twins[i]['decision_time'] for i in idx], dtype=float)
        ks = stats.ks_2samp(live, batch)
        n = live.size
        out[s] = {
            'trials': int(n),
            'live_mean': float(live.mean()), 'batch_mean': float(batch.mean()),
            'live_se': float(live.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan,
            'batch_se': float(batch.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan,
            'ks_statistic': float(ks.statistic), 'ks_pvalue': float(ks.pvalue),
            'different_at_1pct': bool(ks.pvalue < 0.01),
            'live_accuracy': float(np.nanmean([records[i]['accuracy'] for i in idx])),
            'batch_accuracy': float(np.mean([twins[i]['accuracy'] for i in idx])),
            'paired': paired_robots([records[i] for i in idx], [twins[i] for i in idx]),
        }
    return out


def paired_robots(records: list[dict], twins: list[dict]) -> dict:
    """Robot by robot: each live robot against its batch twin (same seed, same robot).

    ``identical_fraction``: robots whose decision time equals the twin's to the step (both
    undecided counts as equal); ``spearman``: rank correlation of the decision times (an
    undecided robot at the trial's t_end); ``robots``: how many pairs.
    """
    live, batch, same = [], [], 0
    for rec, tw in zip(records, twins):
        dt = float(tw['dt'])
        t_end = float(tw['t_end'])
        for a, b in zip(rec.get('robot_decision_time') or [], tw['robot_decision_time']):
            a = math.nan if a is None else float(a)
            b = float(b)
            if (math.isnan(a) and math.isnan(b)) or abs(a - b) < 0.5 * dt:
                same += 1
            live.append(t_end if math.isnan(a) else a)
            batch.append(t_end if math.isnan(b) else b)
    n = len(live)
    rho = math.nan
    if n > 1 and np.ptp(live) > 0 and np.ptp(batch) > 0:
        rho = float(stats.spearmanr(live, batch).statistic)
    elif n > 1 and np.array_equal(live, batch):
        rho = 1.0
    return {'robots': n, 'identical_fraction': same / n if n else math.nan, 'spearman': rho}


def run_live_vs_batch(args) -> int:
    records = load_live_results(args.dir)
    twins = []
    with progress('live-vs-batch', len(records), 'trial', disable=args.no_progress) as update:
        for r in records:
            twins.append(batch_twin(r['path']))
            update(1)
    res = compare_live_batch(records, twins)
    if args.out:
        lines = ['| strategy | trials | live mean (s) | batch mean (s) | KS D | KS p | '
                 'different at 1 % |', '|---|---:|---:|---:|---:|---:|---|']
        for s, v in res.items():
            lines.append(f"| {s} | {v['trials']} | {v['live_mean']:.1f} +- {v['live_se']:.1f} "
                         f"| {v['batch_mean']:.1f} +- {v['batch_se']:.1f} | "
                         f"{v['ks_statistic']:.3f} | {v['ks_pvalue']:.3f} | "
                         f"{'yes' if v['different_at_1pct'] else 'no'} |")
        Path(args.out).write_text('\n'.join(lines) + '\n')
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        for s, v in res.items():
            print(f"{s}: live {v['live_mean']:.1f} s, batch {v['batch_mean']:.1f} s, KS D "
                  f"{v['ks_statistic']:.3f} p {v['ks_pvalue']:.3f}")
    return 1 if any(v['different_at_1pct'] for v in res.values()) and args.strict else 0


def add_parser(sub) -> None:
    p = sub.add_parser('live-summary', help='summarise live trials (run_experiment.sh)',
                       description=run_summary.__doc__ or __doc__)
    p.add_argument('dir', help='folder of live trials (each with result.json)')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')
    p.set_defaults(func=run_summary)
    q = sub.add_parser('live-vs-batch', help='compare live trials with the batch engine')
    q.add_argument('dir', help='folder of live trials (each with result.json, params.yaml)')
    q.add_argument('--json', action='store_true', help='print the comparison as JSON')
    q.add_argument('--out', help='write a markdown table here')
    q.add_argument('--no-progress', action='store_true', help='no progress on stderr')
    q.add_argument('--strict', action='store_true',
                   help='exit 1 if a strategy differs at the 1 %% level')
    q.set_defaults(func=run_live_vs_batch)


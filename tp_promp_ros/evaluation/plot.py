# Copyright 2026 tp_promp_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Figures of the `tp-promp demo` and `tp-promp evaluate` jobs.

matplotlib with the Agg backend; never imported by the core.
"""

import io

import numpy as np


def _frame_marker(ax, pose, label, color, alpha=1.0, length=0.05):
    x, y = pose.b[:2]
    ax.plot(y, x, 's', color=color, ms=7, alpha=alpha, mec='k', mew=0.5)
    ax.arrow(y, x, length * pose.A[1, 0], length * pose.A[0, 0], color=color, alpha=alpha,
             width=0.003, head_width=0.014, length_includes_head=True)
    if label:
        ax.annotate(label, (y, x), xytext=(6, -12), textcoords='offset points', fontsize=8,
                    color=color)


def _sigma_ellipse(mean_xy, cov_xy, n_sigma=2.0, n=40):
    """Points (2, n) of the n-sigma ellipse of a 2-D gaussian."""
    vals, vecs = np.linalg.eigh(cov_xy)
    t = np.linspace(0, 2 * np.pi, n)
    circle = np.stack([np.cos(t), np.sin(t)])
    return mean_xy[:, None] + vecs @ (n_sigma * np.sqrt(np.maximum(vals, 0))[:, None] * circle)


def _plot_prediction(top, side, phases, mean, cov, color, label, outline):
    """Draw one prediction with its 2-sigma band: outlines only, or filled."""
    top.plot(mean[:, 1], mean[:, 0], color=color, lw=1.8, label=label)
    side.plot(phases, mean[:, 2], color=color, lw=1.8, label=label)
    sd = 2.0 * np.sqrt(np.maximum(cov[:, 2, 2], 0.0))
    if outline:
        side.plot(phases, mean[:, 2] - sd, phases, mean[:, 2] + sd, color=color, lw=0.7, ls=':')
    else:
        side.fill_between(phases, mean[:, 2] - sd, mean[:, 2] + sd, color=color, alpha=0.15,
                          lw=0)
    for k in np.linspace(0, len(phases) - 1, 9).round().astype(int):
        e = _sigma_ellipse(mean[k, [1, 0]], cov[k][np.ix_([1, 0], [1, 0])])
        if outline:
            top.plot(e[0], e[1], color=color, lw=0.6, ls=':')
        else:
            top.fill(e[0], e[1], color=color, alpha=0.10, lw=0)


def plot_demo(path, train, truth, phases, predictions, via, frame_poses, split_y=0.0, dpi=90):
    """
    Top view and height (z over phase) of the demos, predictions and ground truth; writes a PNG.

    The top view is seen from above with the robot at the bottom: x (forward)
    points up, y (left) points left.

    predictions: list of (label, mean (T, D), cov (T, D, D), color), each drawn
    with a 2-sigma band (9 ellipses in the top view, a band in z); the first
    one (the baseline) gets outlines only, so it does not hide the others.
    via: (phase, position (3,)) of the via-point, or None.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (top, side) = plt.subplots(1, 2, figsize=(10.5, 4.4),
                                    gridspec_kw={'width_ratios': [1.0, 1.25]})
    top.axvline(split_y, color='0.6', lw=0.8, ls=':')
    top.text(0.01, 0.01, 'extrapolation (y > 0) | training (y < 0)', transform=top.transAxes,
             ha='left', va='bottom', fontsize=7, color='0.4')
    for i, d in enumerate(train):
        lab = 'training demos' if i == 0 else None
        top.plot(d.states[:, 1], d.states[:, 0], color='0.55', lw=0.8, alpha=0.5, label=lab)
        side.plot(d.phase, d.states[:, 2], color='0.55', lw=0.8, alpha=0.5, label=lab)
        for name, color in (('object_a', 'tab:green'), ('object_b', 'tab:purple')):
            _frame_marker(top, d.frames[name], None, color, alpha=0.25, length=0.035)
    gt_xyz = np.column_stack(
        [np.interp(phases, truth.phase, truth.states[:, k]) for k in range(3)])
    top.plot(gt_xyz[:, 1], gt_xyz[:, 0], 'k--', lw=1.4, label='held-out ground truth')
    side.plot(phases, gt_xyz[:, 2], 'k--', lw=1.4, label='held-out ground truth')
    for i, (label, mean, cov, color) in enumerate(predictions):
        _plot_prediction(top, side, phases, mean, cov, color, label, outline=i == 0)
    if via is not None:
        z, p = via
        top.plot(p[1], p[0], '*', color='gold', mec='k', ms=13, label='via-point', zorder=5)
        side.plot(z, p[2], '*', color='gold', mec='k', ms=13, label='via-point', zorder=5)
    for name, color in (('object_a', 'tab:green'), ('object_b', 'tab:purple')):
        if name in frame_poses:
            _frame_marker(top, frame_poses[name], name, color)
    for name, pose in frame_poses.items():
        if name not in ('object_a', 'object_b'):
            _frame_marker(top, pose, name, 'tab:gray')
    top.set(xlabel='y [m] (left)', ylabel='x [m] (forward)', title='top view, 2-sigma ellipses')
    top.set_aspect('equal', adjustable='datalim')
    top.invert_xaxis()
    side.set(xlabel='phase z', ylabel='height z [m]', title='height over phase, 2-sigma band',
             xlim=(0, 1))
    side.legend(fontsize=7, loc='upper right', framealpha=0.85)
    for ax in (top, side):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    _save_png(fig, path, dpi)
    plt.close(fig)
    return path


def _save_png(fig, path, dpi):
    """Save as a 256-colour palette PNG (a third of the size of the RGBA one, same look)."""
    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format='png')
    buf.seek(0)
    with Image.open(buf) as im:
        im.convert('RGB').quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(
            path, format='PNG', optimize=True)


#: Colours of the evaluation figures, by row order.
EVAL_COLORS = ('tab:blue', 'tab:red', 'tab:orange', 'tab:green', 'tab:purple', 'tab:brown',
               'tab:pink', 'tab:olive')


def plot_evaluation_predictions(path, split, predictions, phases, title='', dpi=90):
    """
    One split in 3-D.

    Training demos, the test demo's truth and every method's predicted mean; writes a PNG.

    predictions: dict label -> mean (T, D) at ``phases`` (metres, world frame);
    the objects of the test scene are drawn as squares with their x axis.  The
    axes span the demos, the truth and the objects (plus a margin); a predicted
    mean leaving that box is cut there and its label says so.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from tp_promp_ros.core.demos import states_at

    fig = plt.figure(figsize=(9.0, 5.4))
    ax = fig.add_axes((0.0, 0.02, 0.64, 0.92), projection='3d')
    for i, d in enumerate(split.train):
        ax.plot(*d.states[:, :3].T, color='0.6', lw=0.8, alpha=0.6,
                label='training demos' if i == 0 else None)
    truth = states_at(split.truth, phases)[:, :3]
    ax.plot(*truth.T, 'k--', lw=1.8, label='test demo (truth)')
    seen = np.concatenate([truth, *(d.states[:, :3] for d in split.train),
                           [p.b for p in split.test.frames.values()]])
    margin = 0.25 * (seen.max(axis=0) - seen.min(axis=0)) + 0.02
    low, high = seen.min(axis=0) - margin, seen.max(axis=0) + margin
    for (label, mean), color in zip(predictions.items(), EVAL_COLORS):
        xyz = np.array(mean, dtype=float)[:, :3]
        outside = np.any((xyz < low) | (xyz > high), axis=1)
        xyz[outside] = np.nan
        ax.plot(*xyz.T, color=color, lw=1.6,
                label=label + (' (cut: leaves the plot)' if outside.any() else ''))
    ax.set(xlim=(low[0], high[0]), ylim=(low[1], high[1]), zlim=(low[2], high[2]))
    for name, pose in split.test.frames.items():
        ax.scatter(*pose.b, marker='s', s=40, color='k', depthshade=False)
        ax.quiver(*pose.b, *(0.06 * pose.A[:, 0]), color='k', lw=1.0, arrow_length_ratio=0.3)
        ax.text(*(pose.b + [0.0, 0.0, -0.04]), name, fontsize=7, ha='center')
    ax.set(xlabel='x [m]', ylabel='y [m]')
    ax.zaxis.set_rotate_label(False)
    ax.set_zlabel('z [m]', rotation=90)
    ax.view_init(elev=28, azim=-120)
    fig.suptitle(
        title or f"split {split.index}: every method's predicted mean for the test scene",
        fontsize=10)
    fig.legend(*ax.get_legend_handles_labels(), loc='center left', bbox_to_anchor=(0.64, 0.5),
               fontsize=8, frameon=False)
    _save_png(fig, path, dpi)
    plt.close(fig)
    return path


def plot_evaluation_errors(path, evaluation, title='', dpi=90):
    """
    Mean error with +/- 1 SD bars per method at start, middle, end and on average; writes a PNG.

    Positions in mm; for 7-D states a second panel shows the quaternion distance.
    A panel's height is capped at 2.5 times the median over methods of their
    highest mean + SD, so one diverging method cannot flatten the others; a
    bar above the cap is cut and labelled with its mean.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from .protocol import POINTS

    rows, n = evaluation.rows, len(POINTS)
    panels = [('position error [mm]', slice(0, n))]
    if evaluation.dim == 7:
        panels.append(('quaternion distance', slice(n, 2 * n)))
    fig, axes = plt.subplots(1, len(panels), figsize=(7.6 * len(panels)**0.5, 4.2), squeeze=False)
    width = 0.8 / len(rows)
    x = np.arange(n)
    for ax, (ylabel, cols) in zip(axes[0], panels):
        scale = evaluation.columns[cols.start].scale
        stats = [tuple(scale * v[cols] for v in row.summary()) for row in rows]
        tops = [(mean + sd).max() for mean, sd in stats]
        cap = min(2.5 * np.median(tops), 1.05 * max(tops))
        for i, (row, (mean, sd), color) in enumerate(zip(rows, stats, EVAL_COLORS)):
            xs = x + (i - (len(rows) - 1) / 2) * width
            ax.bar(xs, np.minimum(mean, cap), width, yerr=np.where(mean < cap, sd, 0.0),
                   color=color, capsize=2, error_kw={'lw': 0.8}, label=row.label)
            for xi, m in zip(xs, mean):
                if m >= cap:
                    ax.text(xi, 0.97 * cap, f'{m:.3g}', rotation=90, ha='center', va='top',
                            fontsize=7)
        ax.set_xticks(x, POINTS)
        ax.set(ylabel=ylabel, ylim=(0, cap))
        ax.grid(axis='y', alpha=0.3)
    fig.suptitle(
        title or f'error vs the test demo over {evaluation.n_repeats} splits (mean +/- SD)',
        fontsize=10)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc='lower center', ncol=3, fontsize=7,
               frameon=False)
    fig.tight_layout(rect=(0.0, 0.1, 1.0, 1.0))
    _save_png(fig, path, dpi)
    plt.close(fig)
    return path


def plot_online_ratios(path, rows_by_label, dpi=90):
    """
    Rest-of-motion and end error ratios (observed / static) vs the observed fraction; a PNG.

    rows_by_label: label -> its :class:`~.online.OnlineRow` s, one line each; the dotted line
    is issue 21's target for the rest (0.85).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), sharey=True)
    for (label, rows), color in zip(rows_by_label.items(), EVAL_COLORS):
        fractions = [100 * r.fraction for r in rows]
        ratios = np.array([r.ratios() for r in rows])
        for ax, k in zip(axes, (0, 1)):
            ax.plot(fractions, ratios[:, k], 'o-', color=color, label=label)
    for ax, what in zip(axes, ('rest of the motion', 'end point')):
        ax.axhline(1.0, color='k', lw=0.8)
        ax.set(title=f'{what}: observed / static', xlabel='observed [% of the motion]')
        ax.grid(alpha=0.3)
    axes[0].axhline(0.85, color='k', lw=0.8, ls=':')
    axes[0].set_ylabel('ratio of mean errors')
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    _save_png(fig, path, dpi)
    plt.close(fig)
    return path
